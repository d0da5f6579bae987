"""A domain declared outside the package (`tests/third_party/hierarl_door`) works everywhere a
built-in one does, without an edit to hierarl: the command line's trials and plans, a spec
file, a comparison, Gymnasium, the registry's refusals.

The command-line cases run in a fresh process whose path holds the third-party folder, so that
the domain is found the way an installed package's is: by its `hierarl.domains` entry point
(the folder carries the `dist-info` metadata pip would write).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import pytest

import hierarl as hr
from hierarl.errors import SpecError

THIRD_PARTY = Path(__file__).parent / "third_party"


def _hierarl(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(THIRD_PARTY)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])}
    return subprocess.run([sys.executable, "-m", "hierarl.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def door():
    sys.path.insert(0, str(THIRD_PARTY))
    try:
        import hierarl_door

        hr.register_domain(hierarl_door.DOMAIN)
        yield hierarl_door
    finally:
        sys.path.remove(str(THIRD_PARTY))


def test_the_registered_world_is_found_by_name_class_and_gymnasium(door):
    assert "door" in hr.world_names()
    world = hr.make_world("door")
    assert isinstance(world, door.Door)
    from hierarl.worlds import Door  # the registry serves every world class by name

    assert Door is door.Door
    env = gymnasium.make("hierarl_door/Door-v0")
    obs, info = env.reset(seed=3)
    assert info["min_steps"] == world.min_steps(tuple(obs), {"door": 1})
    from gymnasium.utils.env_checker import check_env

    check_env(env.unwrapped, skip_render_check=True)


def test_registering_a_taken_name_is_refused_with_the_owner(door):
    clash = hr.Domain("other", worlds={"gripper": door.Door})
    with pytest.raises(SpecError, match=r"world 'gripper' is already registered by domain "
                                        r"'gripper'"):
        hr.register_domain(clash)
    assert hr.register_domain(door.DOMAIN) is door.DOMAIN  # the same record again: a no-op


def test_a_spec_file_names_the_world_and_its_hierarchy(door, tmp_path):
    from hierarl.experiments.spec import expand, load_spec
    from hierarl.experiments.trials import TrialRun

    path = tmp_path / "door.toml"
    path.write_text('name = "door"\ntrials = 20\nmax_steps = 100\n[world]\nkind = "door"\n'
                    '[agents.q]\nkind = "hierarchy"\nname = "open-door"\n'
                    '[agents.p]\nkind = "planner"\nmode = "declared"\n')
    for config in expand(load_spec(path)):
        world, factory, kwargs = config.build()
        run = TrialRun(world, factory, **kwargs)
        records = [run.step() for _ in range(kwargs["trials"])]
        assert all(r["success"] for r in records[-5:])
        if config.label == "p":  # the declared table is exact: every trial is optimal
            assert all(r["efficiency"] == 1.0 for r in records)
    path.write_text('name = "door"\n[world]\nkind = "dor"\n[agents.q]\nkind = "flat"\n')
    with pytest.raises(SpecError, match=r"world: given 'dor'.*did you mean 'door'"):
        load_spec(path)


def test_the_command_line_runs_trials_plans_and_compares_on_it(tmp_path):
    for agent in ("open-door", "planner:declared", "flat", "sarsa"):
        out = tmp_path / agent.replace(":", "_")
        done = _hierarl("trials", "door", "--agent", agent, "--trials", "20", "--max-steps",
                        "100", "--out", str(out), cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        assert {"trials.jsonl", "summary.json", "efficiency.svg", "efficiency.png"} <= \
            {p.name for p in out.iterdir()}
        records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
        assert len(records) == 20 and records[0]["goal"] == {"door": 1.0}
    planned = _hierarl("plan", "door", "--seed", "2", "--json", cwd=tmp_path)
    assert planned.returncode == 0, planned.stderr
    plan = json.loads(planned.stdout)
    assert plan["steps"] and all("operator" in step for step in plan["steps"])
    refused = _hierarl("trials", "door", "--agent", "lattice-planner", "--out",
                       str(tmp_path / "x"), cwd=tmp_path)
    assert refused.returncode == 2 and "Navigation" in refused.stderr
    assert "Traceback" not in refused.stderr and not (tmp_path / "x" / "trials.jsonl").exists()
    report = tmp_path / "door" / "report.html"
    compared = _hierarl("compare", str(THIRD_PARTY / "door_compare.toml"), "--out",
                        str(report.parent),
                        "-j", "1", cwd=tmp_path)
    assert compared.returncode == 0, compared.stderr
    assert report.stat().st_size > 0 and "<svg" in report.read_text()
