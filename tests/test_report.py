"""The comparison report (`write_report`): built from a small comparison directory of REAL runs
(a sweep for the main and sensitivity stores, trial runs tagged before/after a goal change for
the adaptation store, a trained policy pickle), then checked against the run files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from hierarl.activities import HierarchicalQ, PersistentExecutor, QSpec
from hierarl.agent import Trained
from hierarl.activities.hierarchy import Hierarchy
from hierarl.approximators import LinearLMS
from hierarl.errors import SpecError
from hierarl.examples import obtain
from hierarl.planner import Planner
from hierarl.experiments.report import write_report
from hierarl.experiments.results import group_results
from hierarl.experiments.spec import ExperimentSpec
from hierarl.experiments.store import RunStore, RunWriter, run_id
from hierarl.experiments.procedures import run_experiment
from hierarl.experiments.trials import TrialRun
from hierarl.worlds import GripperBlock

WORLD = {"kind": "gripper", "start_distance": [1, 6], "start_arm": [0, 4]}
AGENTS = {"q": {"kind": "hierarchy", "spec": {"approximator": "LinearLMS"}},
          "plan": {"kind": "planner", "mode": "declared"}}
BLOCK, TRIALS, AT = 10, 30, 20
NEW_GOAL = {"gripping": 1, "block_elevation": 10.0}


def _world() -> GripperBlock:
    return GripperBlock(start_distance=(1, 6), start_arm=(0, 4))


def _adaptation_store(directory: Path, seeds: int = 2, after: int = 20) -> None:
    """Runs of both agents trained AT trials on the paper's goal, then `after` trials on
    NEW_GOAL (the hierarchy keeps its learners, the planner gets the new goal), written as
    `hierarl compare` does: one run per agent and seed, trials tagged with their phase."""
    spec = QSpec(approximator=LinearLMS)
    for label in ("q", "plan"):
        for seed in range(seeds):
            world = _world()
            agent = HierarchicalQ(obtain(world), spec) if label == "q" else Planner("declared")
            before = TrialRun(world, agent, AT, seed)
            while not before.done:
                before.step()
            if label == "q":
                changed = PersistentExecutor(Hierarchy(obtain(world, elevation=10), world), spec,
                                             np.random.default_rng([seed, 1]))
                changed.adopt_learners(before.agent)
            else:
                changed = before.agent
                changed.retarget(world, NEW_GOAL)
            rest = TrialRun(world, Trained(changed), after, [seed, 1])
            while not rest.done:
                rest.step()
            config = {"label": label, "point": {},
                      "change": {"at": AT, "name": "goal: lift only to 10"}}
            with RunWriter(directory, run_id(config, seed), config, seed) as writer:
                writer.write_trials([{**r, "phase": "before"} for r in before.records])
                writer.write_trials([{**r, "trial": AT + r["trial"], "phase": "after"}
                                     for r in rest.records])
                writer.finish(None)


def build_comparison(root: Path) -> Path:
    """A whole comparison directory as `hierarl compare` writes it, small enough for a test."""
    base = {"world": WORLD, "agents": AGENTS, "trials": TRIALS, "block": BLOCK, "seeds": 2}
    run_experiment(ExperimentSpec.model_validate({"name": "main", **base}), root / "main",
              backend="sequential")
    # q_limit 0.5 is below one step's distance reduction: those runs diverge at once
    sens = {**base, "agents": {"q": AGENTS["q"]},
            "sweep": {"agents.q.spec.alpha": [0.1, 0.3], "agents.q.spec.q_limit": [1e6, 0.5]}}
    run_experiment(ExperimentSpec.model_validate({"name": "sensitivity", **sens}), root / "sensitivity",
              backend="sequential")
    _adaptation_store(root / "adapt-lift")
    world = _world()
    policy = TrialRun(world, HierarchicalQ(obtain(world), QSpec(approximator=LinearLMS)), TRIALS,
                      [0, 0])
    while not policy.done:
        policy.step()
    (root / "policies").mkdir()
    policy.save(root / "policies" / "q.pkl")
    (root / "comparison.json").write_text(json.dumps({
        "schema": 1, "name": "test comparison", "world": "gripper, start distance 1-6",
        "block": BLOCK, "main": "main", "sensitivity": "sensitivity",
        "adaptations": [{"name": "goal: lift only to 10", "dir": "adapt-lift", "kind": "goal",
                         "at": AT, "description": "the goal becomes block_elevation = 10"}],
        "policies": {"q": "policies/q.pkl"},
        "plan_start": {"aperture": 7, "gripping": -1, "arm_height": 3, "distance": 5,
                       "block_elevation": 0},
        "timing": {"wall_seconds": 12.5}}))
    return root


@pytest.fixture(scope="module")
def comparison(tmp_path_factory) -> Path:
    return build_comparison(tmp_path_factory.mktemp("comparison"))


@pytest.fixture(scope="module")
def report(comparison) -> tuple[Path, Path]:
    return write_report(comparison, comparison / "report.html")


def _metric(html: str, key: str) -> str:
    """The text of the cell tagged `data-metric="key"`."""
    match = re.search(rf'data-metric="{re.escape(key)}"[^>]*>([^<]*)<', html)
    assert match, f"no cell {key!r} in the report"
    return match.group(1)


def test_report_is_one_self_contained_file(report):
    html_path, md_path = report
    html = html_path.read_text()
    assert html.count("<svg") >= 5  # curves, adaptation, sensitivity, tree, phi maps
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:|#)""", html)  # nothing to load
    assert "url(http" not in html and "@import" not in html and "<script" not in html
    # the only URLs are XML namespace names (identifiers, never fetched)
    assert not re.search(r"https?://", re.sub(r'xmlns(:\w+)?="[^"]*"', "", html))
    assert "How to read this report" in html
    for axis in ("efficiency (primitive steps / minimum steps)", "trial", "(state units)"):
        assert axis in html


def test_final_iqm_shown_equals_the_run_files(report, comparison):
    """Recomputed from the JSONL lines themselves, not through the report's code path."""
    html = report[0].read_text()
    finals = []
    for path in sorted((comparison / "main").glob("*.jsonl")):
        lines = [json.loads(line) for line in path.read_text().splitlines()]
        if lines[0]["config"]["label"] != "q":
            continue
        eff = [t["efficiency"] for t in lines if t["type"] == "trial"]
        finals.append(np.mean([np.mean(eff[i:i + BLOCK]) for i in range(0, len(eff), BLOCK)]))
    assert len(finals) == 2
    shown = _metric(html, "final_iqm:q").split(" ")[0]
    assert shown == f"{np.mean(finals):.3f}"  # with 2 seeds the IQM is the mean
    assert _metric(html, "final_mean:plan") == "1.000"


def test_learning_cost_and_adaptation_numbers(report, comparison):
    from hierarl.experiments.report import adaptation_metrics, learning_cost

    html = report[0].read_text()
    assert _metric(html, "learning_cost:plan") == "0"  # optimal from the first block
    trials = [{"efficiency": e, "steps": 10} for e in [3, 1.2, 2, 1.4, 1.1, 1.0]]
    assert learning_cost(trials, 2) == 40  # blocks 2.1, 1.7, 1.05: 4 trials before it settled
    assert learning_cost(trials[:4], 2) is None  # last block 1.7: never settled
    store = RunStore(comparison / "adapt-lift")
    plan = [r for r in store.results() if r.config["label"] == "plan"]
    assert all(adaptation_metrics(r.trials, AT, BLOCK).steps_lost == 0 for r in plan)
    assert _metric(html, "steps_lost:goal: lift only to 10:plan").startswith("0 ")


def test_divergence_is_counted(report):
    html = report[0].read_text()
    assert _metric(html, "diverged:q @ agents.q.spec.alpha=0.1, agents.q.spec.q_limit=0.5") == "2"
    assert _metric(html, "diverged:q @ agents.q.spec.alpha=0.1, agents.q.spec.q_limit=1000000.0") == "0"


def test_markdown_has_the_tables(report):
    md = report[1].read_text()
    for caption in ("Final efficiency, learning cost and compute time", "Probability of improvement",
                    "goal: lift only to 10", "Specification sensitivity", "plan of "):
        assert caption in md
    assert md.count("\n| ") >= 8
    for link in re.findall(r"\]\(([^)]+\.svg)\)", md):
        assert (report[1].parent / link).is_file()


def test_report_is_deterministic(report, comparison, tmp_path):
    again, _ = write_report(comparison, tmp_path / "again.html")
    strip = lambda t: re.sub(r"(Built from the runs in )[^<\n]*", r"\1", t)  # noqa: E731
    # wall-clock numbers come from the files too, so even they agree
    assert strip(again.read_text()) == strip(report[0].read_text())
    # where the runs are is said relative to the page, never as this machine's path
    assert str(tmp_path.resolve()) not in again.read_text()
    assert "Built from the runs in this directory" in write_report(
        comparison, comparison / "here.html")[0].read_text()


def test_group_records_keeps_seed_order(comparison):
    store = RunStore(comparison / "main")
    from hierarl.experiments.results import group_records

    records = group_records(store)
    for result in group_results(store, BLOCK):
        assert [r.header["seed"] for r in records[result.key]] == result.seeds
    assert sum(map(len, group_records(RunStore(comparison / "sensitivity"), "failed").values())) == 4


def test_not_a_comparison_names_what_is_missing(tmp_path, comparison):
    with pytest.raises(SpecError, match="no comparison.json.*hierarl compare"):
        write_report(tmp_path)
    meta = json.loads((comparison / "comparison.json").read_text())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "comparison.json").write_text(json.dumps({k: v for k, v in meta.items()
                                                     if k != "plan_start"}))
    with pytest.raises(SpecError, match=r"lacks field\(s\) \['plan_start'\]"):
        write_report(bad)
    (bad / "comparison.json").write_text(json.dumps(meta))
    with pytest.raises(SpecError, match="main store 'main'.*not a directory.*hierarl compare"):
        write_report(bad)


def test_figures_never_switch_the_callers_matplotlib_backend(tmp_path):
    """A notebook's backend stays its own: figures are drawn without pyplot."""
    import subprocess
    import sys

    code = ("import matplotlib\nmatplotlib.use('svg')\n"
            "from hierarl.experiments.plots import plot_efficiency\n"
            "from hierarl.experiments import report_figures\n"
            f"plot_efficiency({{'a': [2.0, 1.5]}}, 10, {str(tmp_path / 'e')!r})\n"
            "import sys\nprint(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["svg", "False"]
    assert (tmp_path / "e.svg").read_text().lstrip().startswith("<?xml")


def test_the_page_opens_with_findings_and_contents_whose_links_resolve(report):
    page = report[0].read_text()
    assert page.index(">Findings</h2>") < page.index("<nav class=\"toc\">") < page.index(
        ">How to read this report</h2>")
    targets = set(re.findall(r'href="#([^"]+)"', page))
    ids = set(re.findall(r'id="([^"]+)"', page))
    assert len(ids) == len(re.findall(r'\sid="([^"]+)"', page))  # each id once, SVGs' too
    assert {"findings", "curves", "adaptation", "sensitivity"} <= targets <= ids
    findings_list = page[page.index(">Findings</h2>"):page.index('<nav class="toc">')]
    assert findings_list.count("<li>") >= 3
    md = report[1].read_text()
    assert md.index("## Findings") < md.index("## How to read this report")
    assert all(f'<a id="{t}"></a>' in md for t in re.findall(r"\]\(#([^)]+)\)", md))


def test_a_plan_learned_activity_shows_its_induced_policy_not_a_q_map(comparison, tmp_path):
    """A hierarchy with a plan-learned activity has no Q function there to map: the policy
    view prints the rules induced from its plans instead (and maps the Q-learned ones)."""
    import shutil

    from hierarl.planner import Plans

    directory = tmp_path / "comparison"
    shutil.copytree(comparison, directory)
    world = _world()
    agent = HierarchicalQ(obtain(world), QSpec(approximator=LinearLMS), learners={"Reach": Plans()})
    run = TrialRun(world, agent, TRIALS, [0, 0])
    while not run.done:
        run.step()
    run.save(directory / "policies" / "q.pkl")
    html, _ = write_report(directory, directory / "report.html")
    page = Path(html).read_text()
    assert "Reach is plan-learned" in page
    reach = run.agent.nodes["Reach"].control.agent
    fitted = [p for _, p in reach.policies.values() if p.fitted]
    assert fitted and all(p.text().splitlines()[0] in page for p in fitted)
    assert "Obtain" in page  # the Q-learned activities keep their maps
