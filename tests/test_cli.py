"""The command line: outputs, determinism, resuming, and errors that name what is wrong."""

import json

import pytest
from typer.testing import CliRunner

from hierarl.cli import app

runner = CliRunner()


def _trials(out, *extra):
    return runner.invoke(app, ["trials", "gripper", "--agent", "obtain", "--trials", "40",
                               "--seed", "3", "--block", "10", "--out", str(out), *extra])


def _records(path):
    return [{k: v for k, v in json.loads(line).items() if k != "wall_seconds"}
            for line in path.read_text().splitlines()]


def test_trials_writes_records_summary_and_figures(tmp_path):
    result = _trials(tmp_path / "run", "--json")
    assert result.exit_code == 0, result.output
    run = tmp_path / "run"
    records = _records(run / "trials.jsonl")
    assert [r["trial"] for r in records] == list(range(40))
    assert {"trial", "steps", "min_steps", "efficiency", "success"} <= set(records[0])
    summary = json.loads((run / "summary.json").read_text())
    assert len(summary["blocks"]) == 4
    assert summary["final_block_mean"] == summary["blocks"][-1]
    assert summary["primitive_steps"] == sum(r["steps"] for r in records)
    assert summary["config"]["spec_name"] == "default"
    assert (run / "efficiency.svg").read_text().lstrip().startswith("<?xml")
    assert (run / "efficiency.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (run / "checkpoint.pkl").exists()


def test_same_seed_gives_identical_records_apart_from_wall_clock(tmp_path):
    assert _trials(tmp_path / "a").exit_code == 0
    assert _trials(tmp_path / "b").exit_code == 0
    a = (tmp_path / "a" / "trials.jsonl").read_text().splitlines()
    b = (tmp_path / "b" / "trials.jsonl").read_text().splitlines()
    strip = lambda line: {k: v for k, v in json.loads(line).items() if k != "wall_seconds"}  # noqa
    assert [strip(x) for x in a] == [strip(x) for x in b]


def test_the_paper_preset_and_the_stepwise_executor_are_selectable(tmp_path):
    result = _trials(tmp_path / "p", "--spec", "utgoff-cohen-1998", "--executor", "stepwise")
    assert result.exit_code == 0, result.output
    config = json.loads((tmp_path / "p" / "summary.json").read_text())["config"]
    assert config["spec_name"] == "utgoff-cohen-1998" and config["executor"] == "stepwise"
    assert config["spec"]["operators"] == "all" and config["spec"]["state"] == "mapped"


def test_resume_continues_a_checkpointed_run_to_the_same_records(tmp_path):
    from hierarl import GripperBlock, HierarchicalQ, QSpec
    from hierarl.examples import obtain
    from hierarl.experiments import TrialRun

    world = GripperBlock()
    run = TrialRun(world, HierarchicalQ(obtain(world), QSpec()), 40, 3,
                   config={"spec_name": "default", "label": "obtain (default)"})
    for _ in range(25):
        run.step()
    (tmp_path / "r").mkdir()
    run.save(tmp_path / "r" / "checkpoint.pkl")   # as if killed after trial 25
    result = _trials(tmp_path / "r", "--resume")
    assert result.exit_code == 0, result.output
    assert "resuming" in result.output
    assert _trials(tmp_path / "fresh").exit_code == 0
    assert _records(tmp_path / "r" / "trials.jsonl") == _records(tmp_path / "fresh" / "trials.jsonl")


@pytest.mark.parametrize("args, words", [
    (["trials", "gripper", "--bogus"], ["--bogus"]),
    (["trials", "gripper", "--spec", "nope"], ["--spec", "utgoff-cohen-1998"]),
    (["trials", "mars"], ["mars", "gripper"]),
    (["trials", "gripper", "--executor", "x"], ["--executor", "persistent", "stepwise"]),
    (["trials", "gripper", "--trials", "0"], ["--trials"]),
    (["show", "nothing"], ["nothing", "obtain"]),
])
def test_bad_flags_and_values_exit_2_with_a_message_naming_them(args, words):
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    for w in words:
        assert w in result.output


def test_a_corrupt_checkpoint_is_refused_with_exit_2(tmp_path):
    import pickle

    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "checkpoint.pkl").write_bytes(pickle.dumps({"not": "a run"}))
    result = _trials(tmp_path / "r", "--resume")
    assert result.exit_code == 2
    assert "checkpoint" in result.output and "Traceback" not in result.output


def test_show_prints_the_tree_with_goals():
    result = runner.invoke(app, ["show", "obtain"])
    assert result.exit_code == 0
    for name in ("Obtain", "Reach", "Grasp", "Arm(height=0)", "Arm(height=Maximize)",
                 "distance-1", "loc+1"):
        assert name in result.output


_BROKEN = '''
from hierarl import Activity

def broken(world):
    v = world.space
    return Activity("Root", goal={v.distance: 0, "height": 3}, operators=world.effectors)

def fine(world):
    return Activity("Root", goal={world.space.distance: 0}, operators=world.effectors)
'''


def test_a_users_hierarchy_runs_from_a_file(tmp_path):
    (tmp_path / "mine.py").write_text(_BROKEN)
    result = _trials(tmp_path / "run", "--agent", f"{tmp_path / 'mine.py'}:fine")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "run" / "trials.jsonl").exists()


@pytest.mark.parametrize("command", ["trials", "show"])
def test_a_malformed_hierarchy_exits_2_naming_the_activity_and_the_valid_variables(tmp_path, command):
    (tmp_path / "mine.py").write_text(_BROKEN)
    agent = f"{tmp_path / 'mine.py'}:broken"
    if command == "trials":
        args = ["trials", "gripper", "--trials", "5", "--out", str(tmp_path / "r"), "--agent", agent]
    else:
        args = ["show", agent]
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    for word in ("'Root'", "'height'", "arm_height", "distance"):
        assert word in result.output


@pytest.mark.parametrize("agent, words", [
    ("nobody", ["nobody", "obtain"]),
    ("no_such_module_xyz:f", ["no_such_module_xyz"]),
    ("hierarl.examples:nothing", ["nothing"]),
])
def test_an_unknown_agent_exits_2_naming_it(tmp_path, agent, words):
    result = _trials(tmp_path / "r", "--agent", agent)
    assert result.exit_code == 2 and "Traceback" not in result.output
    for w in words:
        assert w in result.output


@pytest.mark.parametrize("mode", ["declared", "model"])
def test_the_planner_runs_as_an_agent_with_efficiency_one(tmp_path, mode):
    result = _trials(tmp_path / "p", "--agent", f"planner:{mode}")
    assert result.exit_code == 0, result.output
    records = _records(tmp_path / "p" / "trials.jsonl")
    assert all(r["success"] and r["efficiency"] == 1.0 for r in records)
    assert all(r["info"]["surprises"] == 0 for r in records)


def test_the_learned_planner_counts_its_exploration_in_efficiency(tmp_path):
    result = _trials(tmp_path / "p", "--agent", "planner:learned")
    assert result.exit_code == 0, result.output
    records = _records(tmp_path / "p" / "trials.jsonl")
    assert records[0]["info"]["exploration_steps"] > 0
    assert records[0]["efficiency"] > 1.0          # it had to explore first
    assert records[-1]["efficiency"] == 1.0        # and then plans optimally


def test_plan_prints_an_explained_plan_of_minimum_length():
    result = runner.invoke(app, ["plan", "gripper", "--seed", "3", "--goal", "block_elevation=10"])
    assert result.exit_code == 0, result.output
    assert "block_elevation 0 -> 10" in result.output
    import re
    steps, minimum = map(int, re.search(r"(\d+) steps; minimum (\d+)", result.output).groups())
    assert steps == minimum


@pytest.mark.parametrize("goal, words", [
    ("height=3", ["height", "arm_height"]),
    ("block_elevation=30", ["block_elevation", "30"]),
    ("foo", ["--goal", "VARIABLE=NUMBER"]),
])
def test_plan_refuses_bad_goals_with_exit_2(goal, words):
    result = runner.invoke(app, ["plan", "gripper", "--goal", goal])
    assert result.exit_code == 2 and "Traceback" not in result.output
    for w in words:
        assert w in result.output


def test_show_refuses_a_planner():
    result = runner.invoke(app, ["show", "planner:declared"])
    assert result.exit_code == 2 and "plan" in result.output


def test_schema_prints_the_experiment_spec_schema():
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert {"name", "agents"} <= set(schema["required"])


@pytest.mark.parametrize("agent", ["flat", "sarsa", "planner:learned", "planner:declared"])
def test_every_agent_kind_runs_from_trials_and_writes_the_hierarchy_runs_files(tmp_path, agent):
    out = tmp_path / "run"
    result = runner.invoke(app, ["trials", "gripper", "--agent", agent, "--trials", "6",
                                 "--max-steps", "200", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert {"trials.jsonl", "summary.json", "efficiency.svg", "efficiency.png"} <= \
        {p.name for p in out.iterdir()}
    records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(records) == 6 and all(r["goal"] == {"gripping": 1.0, "block_elevation": 20.0}
                                     for r in records)
    assert json.loads((out / "summary.json").read_text())["config"]["label"] == agent


@pytest.mark.parametrize("agent, reason", [("lattice-planner", "Navigation"),
                                           ("cancelling-controller", "Advection")])
def test_an_agent_that_does_not_support_the_world_is_refused_before_the_first_trial(
        tmp_path, agent, reason):
    result = runner.invoke(app, ["trials", "gripper", "--agent", agent, "--out",
                                 str(tmp_path / "run")])
    assert result.exit_code == 2 and reason in result.output
    assert "Traceback" not in result.output and not (tmp_path / "run").exists()


def test_hierarchy_flags_are_refused_for_other_agents(tmp_path):
    result = runner.invoke(app, ["trials", "gripper", "--agent", "flat", "--spec",
                                 "utgoff-cohen-1998", "--out", str(tmp_path / "run")])
    assert result.exit_code == 2 and "--spec and --executor configure a hierarchy" in result.output


def test_reproduce_is_run_on_the_published_spec(tmp_path):
    small = ["--set", "avoidance_steps=1000", "--set", "following_steps=1000", "--set",
             "block=500", "--set", "window=1", "--seeds", "1", "--backend", "sequential",
             "--quiet", "--json"]
    from hierarl.cli import EXPERIMENTS

    by_name = runner.invoke(app, ["reproduce", "peterson-2001", "--out", str(tmp_path / "a"),
                                  *small])
    assert by_name.exit_code == 0, by_name.output
    by_file = runner.invoke(app, ["run", str(EXPERIMENTS / "peterson_2001.toml"), "--out",
                                  str(tmp_path / "b"), *small])
    assert by_file.exit_code == 0, by_file.output
    assert sorted(p.name for p in (tmp_path / "a").glob("*.jsonl")) == \
        sorted(p.name for p in (tmp_path / "b").glob("*.jsonl"))
    assert (tmp_path / "a" / "summary.json").read_text() == \
        (tmp_path / "b" / "summary.json").read_text()


def test_reproduce_names_the_published_specs_for_an_unknown_name():
    result = runner.invoke(app, ["reproduce", "peterson-200"])
    assert result.exit_code != 0
    said = " ".join(result.output.split())  # the console wraps long lines
    assert "peterson_200.toml" in said and "did you mean 'peterson-2001'" in said
    assert "goal-change" in said and "utgoff-cohen-1998" in said


@pytest.mark.parametrize("name", ["trials", "curriculum", "continuing-transfer",
                                  "shaping-transfer", "flow-shapes"])
def test_schema_describes_every_procedures_spec_files(name):
    result = runner.invoke(app, ["schema", "--procedure", name])
    assert result.exit_code == 0, result.output
    schema = json.loads(result.stdout)
    assert schema["properties"]["procedure"]["default"] == name
    assert schema["additionalProperties"] is False


def test_schema_of_an_unknown_procedure_names_the_valid_ones():
    result = runner.invoke(app, ["schema", "--procedure", "curicculum"])
    assert result.exit_code == 2 and "curriculum" in result.output
