"""Declaring activities and validating hierarchies (`activity.py`, `hierarchy.py`)."""

from __future__ import annotations

import networkx as nx
import pytest

import hierarl as hr
from hierarl import (Activity, Delta, Hierarchy, HierarchyError, Maximize, Minimize, Param,
                     StateSpace, StateVar, World)
from hierarl.examples import obtain
from hierarl.worlds import Effector

VALID_VARS = ["aperture", "gripping", "arm_height", "distance", "block_elevation"]


def _msg(excinfo) -> str:
    return str(excinfo.value)


class Corridor(World):
    """A second, unrelated world: one position variable and two effectors."""

    name = "corridor"

    def __init__(self):
        self.space = StateSpace([StateVar("position", 0, 9)])
        self.effectors = (Effector("left", 0), Effector("right", 1))
        super().__init__()

    def _transition(self, state, effector):
        (p,) = state
        return (max(p - 1, 0),) if effector == 0 else (min(p + 1, 9),)

    def _sample_start(self, rng):
        return (int(rng.integers(0, 10)),)


# ------------------------------------------------------------------------------- each error


def test_cycle_names_the_activity_and_the_cycle(world):
    v = world.space
    child = Activity("Child", goal={v.arm_height: 0}, operators=list(world.effectors))
    parent = Activity("Parent", goal={v.distance: 0}, operators=[child])
    child.operators.append(parent)
    with pytest.raises(HierarchyError) as e:
        Hierarchy(parent, world)
    msg = _msg(e)
    assert "Parent" in msg and "Child" in msg and "cycle" in msg


def test_self_loop_is_a_cycle(world):
    act = Activity("Loop", goal={world.space.distance: 0}, operators=list(world.effectors))
    act.operators.append(act)
    with pytest.raises(HierarchyError, match="'Loop'.*cycle"):
        Hierarchy(act, world)


def test_longer_cycle_below_the_root(world):
    v = world.space
    a = Activity("A", goal={v.arm_height: 0}, operators=list(world.effectors))
    b = Activity("B", goal={v.aperture: 4}, operators=[a])
    c = Activity("C", goal={v.distance: 0}, operators=[b])
    root = Activity("Root", goal={v.gripping: 1}, operators=[c])
    a.operators.append(c)
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    assert all(n in _msg(e) for n in ("A", "B", "C"))


def test_unknown_goal_variable_lists_the_valid_ones(world):
    act = Activity("Lift", goal={"height": 20}, operators=world.effectors)
    with pytest.raises(HierarchyError) as e:
        Hierarchy(act, world)
    msg = _msg(e)
    assert "'Lift'" in msg and "'height'" in msg
    assert str(VALID_VARS) in msg


def test_unknown_goal_variable_deep_in_the_tree_names_that_activity(world):
    v = world.space
    bad = Activity("Wiggle", goal={"wrist": 0}, operators=world.effectors)
    root = Activity("Root", goal={v.distance: 0}, operators=[bad])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    assert "'Wiggle'" in _msg(e) and str(VALID_VARS) in _msg(e)


def test_unknown_goal_variable_of_a_bound_child_names_the_child(world):
    v = world.space
    arm = Activity("Arm", goal={"arm_heigth": Param("height")}, operators=world.effectors)
    root = Activity("Root", goal={v.gripping: 1}, operators=[arm.bind(height=0)])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    assert "'Arm'" in _msg(e) and str(VALID_VARS) in _msg(e)


@pytest.mark.parametrize("var, value, bounds", [("distance", 26, "[0, 25]"),
                                                ("aperture", -1, "[0, 10]"),
                                                ("arm_height", 20.5, "[0, 20]")])
def test_goal_outside_a_variables_bounds(world, var, value, bounds):
    act = Activity("Far", goal={var: value}, operators=world.effectors)
    with pytest.raises(HierarchyError) as e:
        Hierarchy(act, world)
    msg = _msg(e)
    assert "'Far'" in msg and var in msg and bounds in msg


def test_goal_at_the_bounds_is_valid(world):
    v = world.space
    Hierarchy(Activity("Edge", goal={v.distance: 25, v.aperture: 0}, operators=world.effectors),
              world)


def test_binding_outside_the_childs_variable_bounds(world):
    v = world.space
    arm = Activity("Arm", goal={v.arm_height: Param("height")}, operators=world.effectors)
    root = Activity("Root", goal={v.gripping: 1}, operators=[arm.bind(height=21)])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    msg = _msg(e)
    assert "'Root'" in msg and "Arm" in msg and "arm_height" in msg and "[0, 20]" in msg


def test_activity_without_operators():
    with pytest.raises(HierarchyError) as e:
        Activity("Idle", goal={"distance": 0}, operators=[])
    assert "'Idle'" in _msg(e) and "operators" in _msg(e)


def test_activity_with_empty_goal(world):
    with pytest.raises(HierarchyError, match="'Aimless'"):
        Activity("Aimless", goal={}, operators=world.effectors)


@pytest.mark.parametrize("name", ["", None, 3])
def test_activity_name_must_be_a_non_empty_string(world, name):
    with pytest.raises(HierarchyError):
        Activity(name, goal={"distance": 0}, operators=world.effectors)


def test_binding_a_parameter_the_child_does_not_have(world):
    arm = Activity("Arm", goal={world.space.arm_height: Param("height")},
                   operators=world.effectors)
    with pytest.raises(HierarchyError) as e:
        arm.bind(heigth=0)
    msg = _msg(e)
    assert "'Arm'" in msg and "heigth" in msg and "['height']" in msg


def test_binding_an_activity_without_parameters(world):
    reach = Activity("Reach", goal={world.space.distance: 0}, operators=world.effectors)
    with pytest.raises(HierarchyError) as e:
        reach.bind(height=0)
    assert "'Reach'" in _msg(e) and "none" in _msg(e)


def test_a_parameter_left_unbound(world):
    v = world.space
    arm = Activity("Arm", goal={v.arm_height: Param("height")}, operators=world.effectors)
    root = Activity("Root", goal={v.gripping: 1}, operators=[arm])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    msg = _msg(e)
    assert "'Root'" in msg and "'Arm'" in msg and "height" in msg and "bind(height=" in msg


def test_root_with_a_parameter(world):
    arm = Activity("Arm", goal={world.space.arm_height: Param("height")},
                   operators=world.effectors)
    with pytest.raises(HierarchyError) as e:
        Hierarchy(arm, world)
    assert "'Arm'" in _msg(e) and "height" in _msg(e)


def test_passing_down_a_parameter_the_parent_does_not_have(world):
    v = world.space
    arm = Activity("Arm", goal={v.arm_height: Param("height")}, operators=world.effectors)
    mid = Activity("Mid", goal={v.distance: Param("d")}, operators=[arm.bind(height=Param("h"))])
    root = Activity("Root", goal={v.gripping: 1}, operators=[mid.bind(d=0)])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    msg = _msg(e)
    assert "'Mid'" in msg and "'h'" in msg and "['d']" in msg


def test_passing_down_the_parents_parameter_is_valid(world):
    v = world.space
    arm = Activity("Arm", goal={v.arm_height: Param("height")}, operators=world.effectors)
    mid = Activity("Mid", goal={v.distance: Param("h")}, operators=[arm.bind(height=Param("h"))])
    Hierarchy(Activity("Root", goal={v.gripping: 1}, operators=[mid.bind(h=0)]), world)


def test_binding_a_delta_is_refused(world):
    arm = Activity("Arm", goal={world.space.arm_height: Param("height")},
                   operators=world.effectors)
    with pytest.raises(HierarchyError, match="'Arm'"):
        arm.bind(height=Delta(1))


def test_an_effector_from_another_world(world):
    corridor = Corridor()
    act = Activity("Walk", goal={world.space.distance: 0}, operators=list(corridor.effectors))
    with pytest.raises(HierarchyError) as e:
        Hierarchy(act, world)
    msg = _msg(e)
    assert "'Walk'" in msg and "'left'" in msg
    assert str([e.name for e in world.effectors]) in msg


def test_a_foreign_effector_sharing_a_name_but_not_the_index(world):
    impostor = Effector("loc+1", 2)
    act = Activity("Walk", goal={world.space.distance: 0}, operators=[impostor])
    with pytest.raises(HierarchyError, match="'Walk'"):
        Hierarchy(act, world)


def test_a_foreign_effector_with_an_out_of_range_index(world):
    act = Activity("Walk", goal={world.space.distance: 0}, operators=[Effector("loc+1", 9)])
    with pytest.raises(HierarchyError, match="'Walk'"):
        Hierarchy(act, world)


def test_corridor_hierarchy_is_valid_in_its_own_world():
    corridor = Corridor()
    act = Activity("Walk", goal={corridor.space.position: 0}, operators=corridor.effectors)
    assert Hierarchy(act, corridor).activities == {"Walk": act}


def test_two_different_activities_with_one_name(world):
    v = world.space
    a1 = Activity("Move", goal={v.distance: 0}, operators=world.effectors)
    a2 = Activity("Move", goal={v.arm_height: 0}, operators=world.effectors)
    root = Activity("Root", goal={v.gripping: 1}, operators=[a1, a2])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(root, world)
    assert "'Move'" in _msg(e) and "unique" in _msg(e)


def test_one_activity_used_twice_is_not_a_duplicate(world):
    v = world.space
    a = Activity("Move", goal={v.distance: 0}, operators=world.effectors)
    b = Activity("B", goal={v.arm_height: 0}, operators=[a])
    h = Hierarchy(Activity("Root", goal={v.gripping: 1}, operators=[a, b]), world)
    assert set(h.activities) == {"Root", "Move", "B"}


@pytest.mark.parametrize("target", ["zero", None, True, [1], {1: 2}])
def test_bad_target_type(world, target):
    with pytest.raises(HierarchyError) as e:
        Activity("Odd", goal={world.space.distance: target}, operators=world.effectors)
    msg = _msg(e)
    assert "'Odd'" in msg and "distance" in msg
    assert all(w in msg for w in ("number", "Maximize", "Minimize", "Param", "Delta"))


def test_bad_binding_value_type(world):
    arm = Activity("Arm", goal={world.space.arm_height: Param("height")},
                   operators=world.effectors)
    with pytest.raises(HierarchyError, match="'Arm'"):
        arm.bind(height="top")


def test_bad_operator_type(world):
    act = Activity("Walk", goal={world.space.distance: 0}, operators=["loc+1"])
    with pytest.raises(HierarchyError) as e:
        Hierarchy(act, world)
    assert "'Walk'" in _msg(e) and "Effector" in _msg(e) and "Activity" in _msg(e)


def test_root_must_be_an_activity(world):
    arm = Activity("Arm", goal={world.space.arm_height: Param("height")},
                   operators=world.effectors)
    with pytest.raises(HierarchyError, match="root"):
        Hierarchy(arm.bind(height=0), world)


def test_bad_param_name():
    with pytest.raises(HierarchyError):
        Param("not a name")


# ------------------------------------------------------------------------- declaring basics


def test_activity_goal_keys_are_names_and_params_are_collected(world):
    v = world.space
    act = Activity("X", goal={v.arm_height: Param("h"), "distance": Delta(-1),
                              v.aperture: Maximize, v.block_elevation: Minimize},
                   operators=world.effectors)
    assert list(act.goal) == ["arm_height", "distance", "aperture", "block_elevation"]
    assert act.params == {"h"}
    assert act.bind(h=3).name == "X(h=3)"
    assert act.bind(h=Maximize).name == "X(h=Maximize)"
    assert hr.Binding(act, {}).name == "X"


# --------------------------------------------------------------------- the example hierarchy


MOVES = ["distance-1", "distance+1", "aperture-1", "aperture+1", "arm_height-1", "arm_height+1"]


def test_example_hierarchy_graph(world):
    h = Hierarchy(obtain(world), world)
    g = h.graph
    assert isinstance(g, nx.MultiDiGraph)
    acts = {("activity", n) for n in ["Obtain", "Reach", "Grasp", "Arm"] + MOVES}
    effs = {("effector", e.name) for e in world.effectors}
    assert set(g.nodes) == acts | effs
    assert set(h.activities) == {n for _, n in acts}
    assert next(iter(h.activities)) == "Obtain"

    root = ("activity", "Obtain")
    assert sorted(v[1] for _, v in g.out_edges(root)) == ["Arm", "Arm", "Grasp", "Reach"]
    arm_bindings = [d["binding"] for _, v, d in g.out_edges(root, data=True) if v[1] == "Arm"]
    assert {"height": 0} in arm_bindings and {"height": Maximize} in arm_bindings
    for mid in ("Reach", "Grasp", "Arm"):
        assert {v for _, v in g.out_edges(("activity", mid))} == {("activity", m) for m in MOVES}
    for m in MOVES:
        assert {v for _, v in g.out_edges(("activity", m))} == effs
    assert g.number_of_edges() == 4 + 3 * 6 + 6 * 6
    assert nx.is_directed_acyclic_graph(g)
    assert all(g.out_degree(e) == 0 for e in effs)
    assert {g.nodes[n]["kind"] for n in acts} == {"activity"}
    assert {g.nodes[n]["kind"] for n in effs} == {"effector"}


def test_render_text_contains_every_activity_and_goal(world):
    h = Hierarchy(obtain(world), world)
    text = h.render_text()
    for name in h.activities:
        assert name in text
    assert "Arm(height=0)" in text and "Arm(height=Maximize)" in text
    assert text.splitlines()[0].startswith("Obtain")
    # the shared moves are expanded once, then referred back to
    assert "(as above)" in text
    expanded = [ln for ln in text.splitlines() if ln.strip().startswith("distance-1") and "{" in ln]
    assert len(expanded) == 1


def test_walk_visits_root_first_and_every_operator(world):
    h = Hierarchy(obtain(world), world)
    walk = list(h.walk())
    assert walk[0] == (0, "Obtain", ("activity", "Obtain"), True)
    assert {node for _, _, node, _ in walk} == set(h.graph.nodes)
    # children are one level deeper than the parent that lists them
    depths = {label: d for d, label, _, first in walk if first}
    assert depths["Reach"] == 1 and depths["distance-1"] == 2 and depths["loc+1"] == 3


def test_example_with_a_numeric_elevation_is_valid(world):
    h = Hierarchy(obtain(world, elevation=7), world)
    assert h.root.goal["block_elevation"] == 7
