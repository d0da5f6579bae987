"""Comparisons: the spec, its parts as experiments, the comparison directory, resuming."""

from __future__ import annotations

import json

import pytest

from hierarl.errors import SpecError
from hierarl.experiments.compare import (ComparisonSpec, builtin_spec, load_comparison,
                                         run_comparison)
from hierarl.experiments.spec import HierarchySpec, expand
from hierarl.experiments.store import RunStore
from hierarl.experiments.trials import TrialRun

TINY = {
    "name": "tiny", "trials": 20, "block": 10, "seeds": 1,
    "world": {"kind": "gripper", "start_distance": [1, 5], "start_arm": [0, 3]},
    "agents": {"q": {"kind": "hierarchy", "spec": {"approximator": "LinearLMS"}},
               "plan": {"kind": "planner", "mode": "declared"}},
    "adaptation": {"trials": 16, "seeds": 1, "cases": [
        {"change": {"name": "lift only to 3", "at": 10,
                    "goal": {"gripping": 1, "block_elevation": 3}}}]},
    "sensitivity": {"base": "q", "trials": 10, "seeds": 1,
                    "variants": {"alpha 0.1": {"alpha": 0.1}, "gamma 0.5": {"gamma": 0.5}}},
    "plan_start": {"aperture": 6, "gripping": -1, "arm_height": 2, "distance": 4,
                   "block_elevation": 0},
}


def test_the_builtin_comparison_has_every_part_the_report_needs():
    spec = builtin_spec()
    parts = spec.experiments()
    baselines = not spec.left_out()  # the SB3 baselines run only with their extra installed
    assert ("baselines" in parts) == baselines
    assert set(parts) >= {"main", "sensitivity"}
    assert len(parts) == 2 + len(spec.adaptation.cases) + baselines
    kinds = {a.kind for a in spec.agents.values()}
    assert kinds == {"hierarchy", "planner", "plan-learned", "flat"}
    # the plan-learned agent is measured where planning and policy learning differ most
    assert "plan-learned (learned)" in spec.adaptation.agents
    assert {c.change.kind for c in spec.adaptation.cases} == {"goal", "world", "obstruction"}
    assert any(v.gamma and v.gamma > 0 for v in spec.sensitivity.variants.values())
    for name, part in parts.items():
        if name.startswith("adapt-"):
            assert part.change is not None and part.change.at < part.trials


def test_a_cases_goal_is_the_planners_task_before_the_change():
    """The fetch case: the fetch world's default goal is the changed task itself, so its
    planners learn Obtain's goal first, as the hierarchy does."""
    spec = builtin_spec()
    (case,) = [c for c in spec.adaptation.cases if c.world is not None]
    assert case.goal == {"gripping": 1, "block_elevation": 20}
    part = spec.experiments()["adapt-goal-fetch-the-block-back"]
    for label, agent in part.agents.items():
        if agent.kind == "hierarchy":
            assert agent == spec.agents[label]  # its root activity's goal
        else:
            assert agent.goal == case.goal and agent.goal != case.change.goal
    assert all(a.goal is None for a in spec.experiments()["main"].agents.values()
               if a.kind != "hierarchy" and "goal" in type(a).model_fields)


def test_sensitivity_variants_override_the_base_agents_fields():
    parts = ComparisonSpec.model_validate(TINY).experiments()
    agents = parts["sensitivity"].agents
    assert set(agents) == {"q (as given)", "alpha 0.1", "gamma 0.5"}
    assert agents["gamma 0.5"].spec.gamma == 0.5
    assert agents["gamma 0.5"].spec.approximator == "LinearLMS"  # the base's own override kept
    assert agents["q (as given)"] == TINY_SPEC().agents["q"]


def TINY_SPEC() -> ComparisonSpec:
    return ComparisonSpec.model_validate(TINY)


@pytest.mark.parametrize("change, words", [
    ({"adaptation": {**TINY["adaptation"], "agents": ["nobody"]}}, "adaptation.agents ['nobody']"),
    ({"sensitivity": {**TINY["sensitivity"], "base": "plan"}}, "must name a hierarchy agent"),
    ({"adaptation": {**TINY["adaptation"], "trials": 5}}, "change.at = 10 must be below"),
    ({"agents": {**TINY["agents"], "flat": {"kind": "flat"}},
      "adaptation": {**TINY["adaptation"], "cases": [
          {**TINY["adaptation"]["cases"][0], "goal": {"gripping": 1, "block_elevation": 5}}]}},
     "['flat'] do not"),
])
def test_inconsistent_comparisons_are_refused_naming_the_field(change, words):
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
        ComparisonSpec.model_validate({**TINY, **change})


def test_a_comparison_file_reports_every_problem_at_once(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "x"\ntrails = 3\n[agents.q]\nkind = "hierachy"\n')
    with pytest.raises(SpecError) as err:
        load_comparison(path)
    text = str(err.value)
    assert "2 problem(s)" in text and "did you mean 'trials'" in text and "'hierachy'" in text


def test_run_comparison_writes_the_directory_the_report_reads(tmp_path):
    spec = TINY_SPEC()
    description = run_comparison(spec, tmp_path / "c", backend="sequential")
    on_disk = json.loads((tmp_path / "c" / "comparison.json").read_text())
    assert on_disk == json.loads(json.dumps(description))
    assert description["adaptations"][0]["dir"] == "adapt-lift-only-to-3"
    assert description["adaptations"][0]["at"] == 10
    for part, runs in (("main", 2), ("adapt-lift-only-to-3", 2), ("sensitivity", 3)):
        store = RunStore(tmp_path / "c" / part)
        assert len(store.status()) == runs
    adapted = RunStore(tmp_path / "c" / "adapt-lift-only-to-3").results()
    assert {t["phase"] for r in adapted for t in r.trials} == {"before", "after"}
    # the policy of the hierarchy is the trained seed-0 run of main, record for record
    (label, path), = description["policies"].items()
    policy = TrialRun.load(tmp_path / "c" / path)
    main_q = next(r for r in RunStore(tmp_path / "c" / "main").results()
                  if r.config["label"] == label)
    assert [t["steps"] for t in policy.records] == [t["steps"] for t in main_q.trials]
    assert label == "q" and isinstance(TINY_SPEC().agents[label], HierarchySpec)


def test_a_comparison_resumes_without_recomputing(tmp_path):
    spec = TINY_SPEC()
    run_comparison(spec, tmp_path / "c", backend="sequential")
    with pytest.raises(SpecError, match="--resume"):
        run_comparison(spec, tmp_path / "c", backend="sequential")
    again = run_comparison(spec, tmp_path / "c", backend="sequential", resume=True)
    total = sum(len(expand(p)) for p in spec.experiments().values())
    assert again["timing"]["computed"] == 0 and again["timing"]["kept"] == total


def test_hierarl_compare_and_report_from_the_command_line(tmp_path):
    from typer.testing import CliRunner

    from hierarl.cli import app

    spec = tmp_path / "tiny.toml"
    spec.write_text(_toml(TINY))
    runs = tmp_path / "reports" / "tiny"
    out = runs / "report.html"
    runner = CliRunner()
    result = runner.invoke(app, ["compare", str(spec), "--out", str(runs), "--backend",
                                 "sequential"])
    assert result.exit_code == 0, result.output
    assert (runs / "comparison.json").exists() and out.exists()
    assert out.with_suffix(".md").exists()
    first = out.read_text()
    assert "<svg" in first and "tiny" in first
    # nothing it writes names this machine's filesystem: the directory can be moved or sent
    written = [p for p in runs.rglob("*") if p.is_file()]
    assert len(written) > 10
    for where in {str(runs), str(runs.resolve()), str(tmp_path.resolve())}:
        assert [p for p in written if where.encode() in p.read_bytes()] == [], where
    cpu = json.loads((runs / "comparison.json").read_text())["timing"]["cpu_seconds"]
    assert cpu > 0 and "CPU-minutes" in result.output
    out.unlink()
    rebuilt = runner.invoke(app, ["report", str(runs)])
    assert rebuilt.exit_code == 0, rebuilt.output
    assert out.read_text() == first  # rebuilt from the store alone, nothing rerun
    bad = runner.invoke(app, ["compare", str(spec), "--out", str(runs), "--set", "seeds=0"])
    assert bad.exit_code == 2 and "seeds" in bad.output


def _toml(data: dict, prefix: str = "") -> str:
    """A small TOML writer for the test's nested dicts (tables after plain keys)."""
    plain = {k: v for k, v in data.items() if not isinstance(v, dict)}
    lines = [f"{json.dumps(k)} = {_value(v)}" for k, v in plain.items()]
    text = (f"[{prefix}]\n" if prefix else "") + "\n".join(lines) + "\n"
    for k, v in data.items():
        if isinstance(v, dict):
            text += "\n" + _toml(v, f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k))
    return text


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(v)


def test_status_of_a_comparison_directory_has_one_table_per_part(tmp_path):
    from typer.testing import CliRunner

    from hierarl.cli import app

    run_comparison(TINY_SPEC(), tmp_path / "c", backend="sequential")
    result = CliRunner().invoke(app, ["status", str(tmp_path / "c"), "--json"])
    assert result.exit_code == 0, result.output
    tables = json.loads(result.stdout.strip().splitlines()[-1])
    assert {p.rsplit("/", 1)[-1] for p in tables} == {"main", "adapt-lift-only-to-3",
                                                       "sensitivity"}
    assert sum(r["complete"] for r in tables[str(tmp_path / "c" / "main")]) == 2
