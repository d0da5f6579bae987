"""Experiment specs: TOML loading, overrides, sweep expansion, run ids, error reports, schema."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hierarl.activities import QSpec
from hierarl.approximators import LinearLMS
from hierarl.errors import SpecError
from hierarl.planner import Planner
from hierarl.experiments.spec import (ExperimentSpec, HierarchySpec, PlannerSpec, expand,
                                      json_schema, load_spec, parse_overrides)
from hierarl.experiments.trials import TrialRun

VALID = """
name = "alpha sweep"
trials = 5
block = 5
max_steps = 400
seeds = 2

[world]
kind = "gripper"
block_width = 3
start_distance = [1, 10]

[agents.q]
kind = "hierarchy"
preset = "utgoff-cohen-1998"
executor = "persistent"

[agents.q.spec]
approximator = "LinearLMS"
alpha = 0.2
exploration = { epsilon = 0.05, final_epsilon = 0.0, decay_trials = 100 }

[agents.plan]
kind = "planner"
mode = "model"

[sweep]
"agents.q.spec.alpha" = [0.1, 0.3]
"""

# three problems: a misspelt top-level key, a bad literal value, an out-of-range QSpec field
INVALID = """
name = "broken"
trails = 5

[agents.q]
kind = "hierarchy"
preset = "utgof-cohen-1998"

[agents.q.spec]
alpha = 3.0
"""


def _write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def spec_file(tmp_path: Path) -> Path:
    return _write(tmp_path, VALID)


def test_valid_toml_loads_and_round_trips(spec_file: Path) -> None:
    spec = load_spec(spec_file)
    assert spec.world.block_width == 3 and spec.world.start_distance == (1, 10)
    q, plan = spec.agents["q"], spec.agents["plan"]
    assert isinstance(q, HierarchySpec) and isinstance(plan, PlannerSpec)
    qspec = q.qspec()
    assert qspec == QSpec.utgoff_cohen_1998().replace(
        approximator=LinearLMS, alpha=0.2, exploration=qspec.exploration)
    assert qspec.exploration.decay_trials == 100
    assert ExperimentSpec.model_validate(spec.model_dump()) == spec
    assert ExperimentSpec.model_validate_json(spec.model_dump_json()) == spec


def test_models_are_frozen(spec_file: Path) -> None:
    spec = load_spec(spec_file)
    with pytest.raises(Exception):
        spec.trials = 10  # type: ignore[misc]


def test_overrides_are_applied_before_validation(spec_file: Path) -> None:
    spec = load_spec(spec_file, ["trials=7", "agents.q.spec.gamma=0.5", "agents.plan.mode=learned",
                                 'world.start_arm=[0, 5]'])
    assert spec.trials == 7
    assert spec.agents["q"].qspec().gamma == 0.5
    assert spec.agents["plan"].mode == "learned"  # a bare string where TOML does not parse
    assert spec.world.start_arm == (0, 5)
    with pytest.raises(SpecError, match=r"agents\.q\.spec\.gamma.*\[0, 1\]"):
        load_spec(spec_file, ["agents.q.spec.gamma=2"])
    with pytest.raises(SpecError, match="field.path=value"):
        parse_overrides(["trials"])


def test_null_sets_an_optional_field_back_to_unset_and_is_refused_where_a_value_is_needed(
        spec_file: Path) -> None:
    """TOML has no null: `--set field=null` is how a user unsets an optional field (the
    preset's alpha instead of the file's 0.2); a field that needs a value refuses it by name."""
    assert parse_overrides(["a.b=null", 'c="null"']) == {"a.b": None, "c": "null"}
    spec = load_spec(spec_file, ["agents.q.spec.alpha=null"])
    assert spec.agents["q"].spec.alpha is None
    assert spec.agents["q"].qspec().alpha == QSpec.utgoff_cohen_1998().alpha
    with pytest.raises(SpecError, match="trials"):
        load_spec(spec_file, ["trials=null"])


def test_sweep_expands_to_points_agents_seeds_with_stable_distinct_ids(spec_file: Path) -> None:
    spec = load_spec(spec_file)
    runs = expand(spec)
    assert len(runs) == 2 * 2 * 2  # points x agents x seeds
    ids = [r.run_id for r in runs]
    assert len(set(ids)) == len(ids)
    assert ids == [r.run_id for r in expand(load_spec(spec_file))]  # stable across loads
    alphas = {r.point["agents.q.spec.alpha"] for r in runs}
    assert alphas == {0.1, 0.3}
    assert {r.agent.qspec().alpha for r in runs if r.label == "q"} == alphas
    first = runs[0]
    assert first.model_copy(update={"seed": 1}).run_id != first.run_id
    # the experiment name and block size are not part of what a run computes
    renamed = expand(load_spec(spec_file, ['name="other"', "block=1"]))
    assert [r.run_id for r in renamed] == ids


def test_no_sweep_gives_one_run_per_agent_and_seed(tmp_path: Path) -> None:
    spec = load_spec(_write(tmp_path, 'name = "x"\nseeds = 3\n[agents.p]\nkind = "planner"\n'))
    assert [(r.label, r.seed) for r in expand(spec)] == [("p", 0), ("p", 1), ("p", 2)]


def test_invalid_file_reports_every_problem_with_paths_and_suggestions(tmp_path: Path) -> None:
    path = _write(tmp_path, INVALID, "broken.toml")
    with pytest.raises(SpecError) as info:
        load_spec(path)
    message = str(info.value)
    lines = [line.strip() for line in message.splitlines()[1:]]
    assert message.startswith("3 problem(s)") and len(lines) == 3
    assert all(line.startswith("broken.toml: ") for line in lines)
    by_path = {line.split(": ")[1]: line for line in lines}
    assert set(by_path) == {"trails", "agents.q.preset", "agents.q.spec.alpha"}
    assert "did you mean 'trials'?" in by_path["trails"]
    assert "given 'utgof-cohen-1998'" in by_path["agents.q.preset"]
    assert "'default', 'utgoff-cohen-1998'" in by_path["agents.q.preset"]
    assert "did you mean 'utgoff-cohen-1998'?" in by_path["agents.q.preset"]
    assert "given 3.0" in by_path["agents.q.spec.alpha"] and "(0, 1]" in by_path["agents.q.spec.alpha"]


def test_bad_kinds_and_sweep_values_are_reported(tmp_path: Path) -> None:
    text = ('name = "x"\n[world]\nkind = "griper"\n[agents.p]\nkind = "planer"\n'
            '[sweep]\n"agents.p.mode" = ["model", "modle"]\n"agents.p.mdoe" = ["model"]\n')
    with pytest.raises(SpecError) as info:
        load_spec(_write(tmp_path, text))
    message = str(info.value)
    assert "world: given 'griper'" in message and "did you mean 'gripper'?" in message
    assert "agents.p: given 'planer'" in message and "did you mean 'planner'?" in message
    # the bad kind hides the sweep's own problems until it is fixed
    with pytest.raises(SpecError) as info:
        load_spec(_write(tmp_path, text.replace("griper", "gripper").replace("planer", "planner")))
    message = str(info.value)
    assert "agents.p.mode: given 'modle'" in message and "did you mean 'model'?" in message
    assert "agents.p.mdoe: unknown field" in message and "did you mean 'mode'?" in message
    assert message.startswith("2 problem(s)")  # the valid sweep value is not reported


def test_built_run_config_runs_through_trial_run(spec_file: Path) -> None:
    for run in expand(load_spec(spec_file))[::2]:  # one seed of each agent at each point
        world, agent, kwargs = run.build()
        assert isinstance(agent, Planner) == (run.label == "plan")
        trial_run = TrialRun(world, agent, **kwargs)
        while not trial_run.done:
            trial_run.step()
        result = trial_run.result()
        assert len(result.records) == 5
        assert result.config["run_id"] == run.run_id and result.config["label"] == run.label
        assert world.block_width == 3


def test_json_schema_is_json_with_the_top_level_fields() -> None:
    schema = json.loads(json.dumps(json_schema()))
    assert set(schema["properties"]) == {"procedure", "name", "evaluate", "world", "agents", "trials", "block",
                                         "max_steps", "seeds", "seed", "change", "sweep",
                                         "milestone"}
    assert schema["required"] == ["name", "agents"]
    assert schema["additionalProperties"] is False


def test_a_flat_baseline_agent_is_declared_like_any_other(tmp_path) -> None:
    from hierarl.activities import FlatQ

    path = tmp_path / "flat.toml"
    path.write_text('name = "flat"\ntrials = 3\n[agents.flat]\nkind = "flat"\nalpha = 1.0\n'
                    '[agents.flat.exploration]\nepsilon = 0.1\n')
    (run,) = expand(load_spec(path))
    world, agent, kwargs = run.build()
    assert agent == FlatQ(alpha=1.0, exploration=agent.exploration)
    assert agent.exploration.epsilon == 0.1
    assert len(TrialRun(world, agent, **kwargs).step()) > 0
    path.write_text('name = "flat"\n[agents.flat]\nkind = "flat"\nalpha = 0\n')
    with pytest.raises(SpecError, match=r"agents\.flat: .*alpha"):
        load_spec(path)


def test_a_sweep_keeps_an_explicit_none_that_differs_from_the_default() -> None:
    """`appears = None` (the barrier never appears) must not become the default 0 (from the
    first step) at any sweep point: points are applied to the model, not to a dump of it."""
    spec = ExperimentSpec.model_validate({
        "name": "never", "world": {"kind": "obstructed", "appears": None},
        "agents": {"q": {"kind": "hierarchy", "name": "obtain"}},
        "trials": 10, "sweep": {"agents.q.spec.alpha": [0.1, 0.2]}})
    runs = expand(spec)
    assert {r.agent.spec.alpha for r in runs} == {0.1, 0.2}
    assert all(r.world.appears is None for r in runs)


def test_a_sweep_path_that_names_nothing_is_refused_with_the_fields() -> None:
    spec = ExperimentSpec.model_validate({
        "name": "bad", "agents": {"q": {"kind": "hierarchy", "name": "obtain"}},
        "trials": 10, "sweep": {"agents.q.spec.alhpa": [0.1]}})
    with pytest.raises(SpecError, match="'alhpa' is not a field here.*did you mean 'alpha'"):
        expand(spec)
