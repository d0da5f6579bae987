"""`Navigation`: never inside a shape, blocked moves, sonars, arenas, seeding, rendering, Gymnasium."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.errors import WorldError
from hierarl.domains import world_class
from hierarl.worlds import Element, Navigation
from hierarl.domains.navigation import NAVIGATION_ID
from hierarl.worlds.gym import WorldEnv
from hierarl.domains.navigation.world import TURNS


def _clearance(world: Navigation, x: float, y: float) -> float:
    """Distance from (x, y) to the nearest wall or obstacle, computed without pymunk."""
    best = math.inf
    for x0, y0, x1, y1 in world.walls:
        dx, dy = x1 - x0, y1 - y0
        t = min(max(((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        best = min(best, math.hypot(x - x0 - t * dx, y - y0 - t * dy))
    for ob in world.elements():
        if ob.kind == "disc":
            best = min(best, math.hypot(x - ob.x, y - ob.y) - ob.radius)
        else:
            ex = max(abs(x - ob.x) - ob.width / 2, 0.0)
            ey = max(abs(y - ob.y) - ob.height / 2, 0.0)
            inside = abs(x - ob.x) <= ob.width / 2 and abs(y - ob.y) <= ob.height / 2
            best = min(best, -1.0 if inside else math.hypot(ex, ey))
    return best


@settings(max_examples=100, deadline=None)
@given(arena=st.sampled_from(["empty", "loop", "random"]), layout=st.integers(0, 10_000),
       seed=st.integers(0, 2**32 - 1), n_obstacles=st.integers(0, 14),
       step_length=st.floats(0.05, 1.5))
def test_the_robot_never_ends_a_step_inside_a_wall_or_obstacle(arena, layout, seed,
                                                               n_obstacles, step_length):
    # 100 random arenas x 1,000 random steps = 100,000 steps; long steps (up to 6 radii, more
    # than an obstacle's width) would tunnel through a destination-only check
    world = Navigation(arena, seed=layout, n_obstacles=n_obstacles, step_length=step_length)
    rng = np.random.default_rng(seed)
    world.reset(rng)
    for e in rng.integers(0, len(TURNS), size=1000):
        before = world.state
        s = world.step(int(e))
        assert _clearance(world, s[8], s[9]) >= world.radius - 1e-9
        moved = math.hypot(s[8] - before[8], s[9] - before[9])
        assert (s[11], round(moved, 9)) in ((0, round(step_length, 9)), (1, 0.0))


def test_a_move_into_a_wall_is_blocked_keeps_the_position_and_counts_as_a_collision():
    world = Navigation("empty", radius=0.25, step_length=0.2)
    world.set_pose(5.0, 9.6, 90.0)                 # 0.15 of room left between rim and wall
    s = world.step(0)
    assert (s[8], s[9], s[10], s[11]) == (5.0, 9.6, 90.0, 1)
    s = world.step(1)                              # turn +20: 110 degrees, still blocked
    assert (s[8], s[9], s[10], s[11]) == (5.0, 9.6, 110.0, 1)
    s = world.step(3)                              # 170 degrees: almost along it, a free move
    assert s[11] == 0 and s[8] < 5.0 and world.radius < 10.0 - s[9] < 0.4


def test_a_thin_wall_cannot_be_tunnelled_through():
    # a step much longer than the robot crosses the loop's inner wall only if the sweep fails
    world = Navigation("loop", step_length=2.0)
    world.set_pose(2.5, 5.0, 0.0)                  # inner wall at x = 3, centre at 2.5
    s = world.step(0)
    assert s[11] == 1 and s[8] == 2.5


def test_sonars_read_range_fractions_in_the_robots_frame():
    world = Navigation("empty", size=10.0, radius=0.25, sonar_range=2.0)
    s = world.set_pose(5.0, 1.25, 90.0)            # facing +y, wall at y = 0 behind
    assert s[4] == pytest.approx(0.5)              # behind: (1.25 - 0.25) / 2
    assert s[0] == 1.0 and s[2] == 1.0 and s[6] == 1.0   # ahead, left, right: nothing in range
    s = world.set_pose(0.85, 5.0, 90.0)            # left sonar (heading + 90 = -x) sees x = 0
    assert s[2] == pytest.approx(0.3) and s[6] == 1.0


def test_same_seed_same_arena_and_trajectory():
    def run(seed):
        world = Navigation("random", seed=seed)
        rng = np.random.default_rng(7)
        world.reset(rng)
        return world.elements(), [world.step(int(e)) for e in rng.integers(0, 5, size=300)]

    assert run(4) == run(4)
    assert run(4)[0] != run(5)[0]


def test_turn_noise_perturbs_steps_from_the_reset_generator_and_leaves_the_model_nominal():
    def run(noise, seed):
        world = Navigation("random", seed=3, turn_noise=noise)
        rng = np.random.default_rng(seed)
        world.reset(rng)
        return world, [world.step(int(e)) for e in rng.integers(0, 5, size=300)]

    exact, noisy = run(0.0, 7), run(10.0, 7)
    assert noisy[1] == run(10.0, 7)[1]                       # a function of the seed
    assert noisy[1] != run(10.0, 8)[1] and noisy[1] != exact[1]
    world = noisy[0]
    world.set_pose(5.0, 5.0, 90.0)
    for e in range(5):                                        # the model has no noise
        assert world.model(world.state, e)[10] == pytest.approx((90.0 + TURNS[e]) % 360.0)
    errors = []
    for _ in range(2000):                                     # the heading error per step
        h = world.state[10]
        errors.append((world.step(0)[10] - h + 180.0) % 360.0 - 180.0)
    assert abs(np.mean(errors)) < 1.0 and np.std(errors) == pytest.approx(10.0, rel=0.1)


def test_obstacles_can_be_added_and_removed_during_a_trial():
    world = Navigation("empty")
    world.set_pose(5.0, 5.0, 0.0)
    box = world.add_obstacle(Element("box", x=5.6, y=5.0, width=0.4, height=2.0))
    assert world.elements() == [box]
    assert world.step(0)[11] == 1                  # now blocked straight ahead
    world.remove_obstacle(box)
    assert world.elements() == [] and world.step(0)[11] == 0


@pytest.mark.parametrize("kwargs, field", [
    ({"arena": "maze"}, "arena"), ({"radius": -1.0}, "radius"), ({"n_obstacles": -2}, "n_obstacles"),
    ({"step_length": float("nan")}, "step_length"), ({"goal": (20.0, 1.0)}, "goal"),
    ({"turn_noise": -5.0}, "turn_noise"), ({"turn_noise": float("inf")}, "turn_noise"),
])
def test_bad_arguments_are_clear_errors(kwargs, field):
    with pytest.raises(WorldError, match=field):
        Navigation(**kwargs)


def test_bad_obstacles_and_poses_are_clear_errors():
    world = Navigation("empty")
    with pytest.raises(WorldError, match="valid kinds"):
        world.add_obstacle(Element("wall", x=1.0, y=1.0))
    with pytest.raises(WorldError, match="height"):
        world.add_obstacle(Element("box", x=1.0, y=1.0, width=1.0))
    with pytest.raises(WorldError, match="overlaps"):
        world.set_pose(0.1, 5.0, 0.0)
    with pytest.raises(WorldError, match="finite"):
        world.set_pose(5.0, float("nan"), 0.0)
    with pytest.raises(WorldError, match="finite"):
        world.add_obstacle(Element("disc", x=float("inf"), y=1.0, radius=1.0))
    with pytest.raises(WorldError, match="effectors"):
        world.step(7)


def test_goal_holds_within_the_goal_disc():
    world = Navigation("empty", goal=(8.0, 8.0), goal_radius=0.5)
    s = world.set_pose(8.3, 8.3, 0.0)
    assert world.goal_holds(s, world.default_goal)
    assert not world.goal_holds(world.set_pose(8.4, 8.4, 0.0), world.default_goal)


@settings(max_examples=60, deadline=None)
@given(x=st.floats(0.3, 9.7), y=st.floats(0.3, 9.7), heading=st.floats(0.0, 359.9))
def test_goal_gap_is_zero_exactly_where_the_goal_disc_holds(x, y, heading):
    world = Navigation("empty", goal=(7.0, 3.0), goal_radius=0.5)
    s = world.set_pose(x, y, heading)
    gap, bearing = s[world.space.index("goal_gap")], s[world.space.index("goal_bearing")]
    assert (gap == 0.0) == world.goal_holds(s, world.default_goal)
    assert world.goal_holds(s, {"goal_gap": 0.0}) == world.goal_holds(s, world.default_goal)
    assert -180.0 <= bearing < 180.0
    # turning by the bearing faces the goal point
    direction = math.radians(heading + bearing)
    distance = math.hypot(7.0 - x, 3.0 - y)
    assert math.isclose(x + distance * math.cos(direction), 7.0, abs_tol=1e-6)
    assert math.isclose(y + distance * math.sin(direction), 3.0, abs_tol=1e-6)


def test_the_oracle_reads_the_gap_goal_as_the_goal_disc():
    world = Navigation("random", n_obstacles=4, seed=2)
    s = world.reset(np.random.default_rng(0))
    assert world.min_steps(s, {"goal_gap": 0.0}) == world.min_steps(s, world.default_goal)


@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".png", b"\x89PNG")])
def test_renders_svg_and_png(tmp_path, suffix, magic):
    world = Navigation("random", seed=1)
    trajectory = [world.step(int(e)) for e in np.random.default_rng(0).integers(0, 5, 50)]
    path = world.render(tmp_path / f"arena{suffix}", trajectory)
    assert path.read_bytes().startswith(magic)
    with pytest.raises(WorldError, match=".svg or .png"):
        world.render(tmp_path / "arena.pdf")


@pytest.mark.filterwarnings("error")
def test_check_env_passes_on_the_registered_navigation_env():
    env = gymnasium.make(NAVIGATION_ID, arena="loop")
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.shape == (14,) and (info["min_steps"] is None or info["min_steps"] >= 0)


def test_gym_episode_ends_at_the_goal():
    env = WorldEnv(Navigation("empty", goal=(5.0, 6.0)))
    env.reset(seed=0)
    env.world.set_pose(5.0, 5.0, 90.0)
    steps = 0
    terminated = False
    while not terminated:
        _, reward, terminated, truncated, _ = env.step(0)
        steps += 1
        assert reward == -1.0 and not truncated
    assert steps == 3                              # 5.0 -> 5.6 is within 0.5 of 6.0


def test_registered_by_cli_name():
    assert world_class("navigation") is Navigation
