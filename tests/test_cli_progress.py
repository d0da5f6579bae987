"""What the long commands print: progress a log can read (stderr not a TTY), `--quiet`, and
the verdict at the end of `hierarl compare` -- the report's main table and its findings, with
the report's own numbers, a diverging sensitivity variant reported as its result."""

from __future__ import annotations

import copy
import html
import io
import re

import pytest
from rich.console import Console
from typer.testing import CliRunner

from hierarl import cli
from hierarl.cli import app
from hierarl.experiments.report import main_rows, read_comparison
from test_compare import TINY, _toml

runner = CliRunner()

# "run 7/42 done (hierarchy (paper), seed 3) 1m12s elapsed, ETA 6m30s"
PROGRESS = re.compile(r"^(?P<noun>run|trials) (?P<done>\d+)/(?P<total>\d+) (?P<verb>done|diverged"
                      r" after \d+ trials|failed)(?: \((?P<what>.*)\))? (?P<elapsed>\d+[smh]\S*) "
                      r"elapsed, ETA (?P<eta>\d+[smh]\S*|unknown)$")
# a sensitivity variant whose Q values leave q_limit on the first update, on any seed
DIVERGING = "tiny limit"


def _spec(tmp_path, **agents):
    data = copy.deepcopy(TINY)
    data["sensitivity"]["variants"][DIVERGING] = {"q_limit": 0.5}
    data["agents"].update(agents)
    path = tmp_path / "tiny.toml"
    path.write_text(_toml(data))
    return path


def _compare(tmp_path, *extra):
    runs = tmp_path / "r" / "tiny"
    result = runner.invoke(app, ["compare", str(_spec(tmp_path)), "--out", str(runs),
                                 "--backend", "sequential", *extra])
    assert result.exit_code == 0, result.output
    return result, runs, runs / "report.html"


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """One tiny comparison, run through the command line off a terminal."""
    return _compare(tmp_path_factory.mktemp("cmp"))


def test_off_a_terminal_compare_prints_one_line_per_run_with_elapsed_and_eta(compared):
    result, runs, _ = compared
    lines = [m for m in map(PROGRESS.match, result.stderr.splitlines()) if m]
    total = 2 + 2 + 4  # main, the adaptation case, sensitivity (3 variants + as given)
    assert [int(m["done"]) for m in lines] == list(range(1, total + 1))
    assert {int(m["total"]) for m in lines} == {total} and {m["noun"] for m in lines} == {"run"}
    assert all(m["what"].endswith("seed 0") for m in lines)
    assert lines[-1]["eta"] == "0s"


def test_a_diverging_variant_is_reported_as_its_result_not_as_an_error(compared):
    result, _, _ = compared
    text = result.stderr
    assert "error" not in text.lower() and "failed:" not in text
    progress = [m for m in map(PROGRESS.match, text.splitlines()) if m]
    gone = [m for m in progress if m["verb"].startswith("diverged")]
    assert [m["what"] for m in gone] == [f"{DIVERGING}, seed 0"]
    assert f"- {DIVERGING}: diverged in 1 of 1 seeds" in text.splitlines()
    assert "1 diverged (results of their variants, above), 0 failed" in text


def _verdict(text: str) -> dict[str, list[str]]:
    """The verdict's plain table: agent -> its cells, and its findings."""
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("agent "))
    end = lines.index("findings:")
    rows = {}
    for line in lines[head + 1:end]:
        cells = re.split(r"\s{2,}", line.strip())
        rows[cells[0]] = cells[1:]
    findings = []
    for line in lines[end + 1:]:
        if not line.startswith("- "):
            break
        findings.append(line[2:])
    return {"rows": rows, "findings": findings}


def _report_cell(page: str, metric: str) -> str:
    match = re.search(rf'data-metric="{re.escape(html.escape(metric))}"[^>]*>([^<]*)<', page)
    assert match, metric
    return html.unescape(match.group(1))


def test_the_verdict_table_has_the_reports_numbers(compared):
    result, runs, out = compared
    verdict = _verdict(result.stderr)
    page = out.read_text()
    assert set(verdict["rows"]) == {"q", "plan"}
    for agent, (seeds, mean, iqm, cost) in verdict["rows"].items():
        assert mean == _report_cell(page, f"final_mean:{agent}")
        assert iqm == _report_cell(page, f"final_iqm:{agent}")
        assert cost == _report_cell(page, f"learning_cost:{agent}")
        assert seeds == "1"
    # and both are the report's rows, number for number
    for row in main_rows(read_comparison(runs)):
        assert verdict["rows"][row.key][1] == f"{row.final_mean:.3f}"
        low, high = map(float, re.findall(r"[\d.]+", verdict["rows"][row.key][2])[1:])
        assert (low, high) == (round(row.final.low, 3), round(row.final.high, 3))


def test_the_findings_are_stated_from_the_measured_numbers(compared):
    result, runs, out = compared
    verdict = _verdict(result.stderr)
    assert 3 <= len(verdict["findings"]) <= 6
    rows = {r.key: r for r in main_rows(read_comparison(runs))}
    plan, q = rows["plan"], rows["q"]
    assert plan.worst_block == pytest.approx(1.0)  # the declared planner is exact throughout
    assert f"plan is optimal from trial 1 (final {plan.final_text})" in verdict["findings"]
    about_q = next(f for f in verdict["findings"] if f.startswith("q "))
    assert q.final_text in about_q
    if q.learning_cost is None:
        assert f"{q.never} of {q.seeds} seeds never settled" in about_q
    else:
        assert f"{q.learning_cost:,.0f} primitive steps" in about_q
    assert any(f.startswith("after the change 'lift only to 3' at trial 10") and "plan 0"
               in f for f in verdict["findings"])


def test_quiet_prints_no_progress_but_the_verdict(tmp_path):
    result, _, _ = _compare(tmp_path, "--quiet")
    assert not any(map(PROGRESS.match, result.stderr.splitlines()))
    assert "elapsed" not in result.stderr
    assert "findings:" in result.stderr


def test_on_a_terminal_a_bar_and_a_rich_table_with_labels_taken_literally(tmp_path, monkeypatch):
    """Labels are the user's text: one that looks like rich markup must print as written."""
    screen = io.StringIO()
    monkeypatch.setattr(cli, "_err", Console(file=screen, force_terminal=True, width=200))
    path = _spec(tmp_path, **{"plan [bold]x[/bold]": {"kind": "planner", "mode": "declared"}})
    result = runner.invoke(app, ["compare", str(path), "--out", str(tmp_path / "t"),
                                 "--backend", "sequential"])
    assert result.exit_code == 0, result.output
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", screen.getvalue())
    assert "━" in text and "┏" in text  # the bar and the boxed table
    assert "plan [bold]x[/bold]" in text
    assert "elapsed, ETA" not in text  # no plain lines on a terminal


def test_trials_off_a_terminal_prints_every_tenth_and_quiet_silences_it(tmp_path):
    result = runner.invoke(app, ["trials", "gripper", "--trials", "40", "--out",
                                 str(tmp_path / "a")])
    assert result.exit_code == 0, result.output
    lines = [m for m in map(PROGRESS.match, result.stderr.splitlines()) if m]
    assert [int(m["done"]) for m in lines] == list(range(4, 41, 4))
    assert all(m["noun"] == "trials" and m["what"].startswith("eff ") for m in lines)
    quiet = runner.invoke(app, ["trials", "gripper", "--trials", "40", "--out",
                                str(tmp_path / "b"), "--quiet"])
    assert quiet.exit_code == 0, quiet.output
    assert not any(map(PROGRESS.match, quiet.stderr.splitlines()))


def test_run_off_a_terminal_prints_a_line_per_run(tmp_path):
    from test_sweep import SMALL

    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    result = runner.invoke(app, ["run", str(spec), "--out", str(tmp_path / "s"),
                                 "--backend", "sequential"])
    assert result.exit_code == 0, result.output
    lines = [m for m in map(PROGRESS.match, result.stderr.splitlines()) if m]
    assert [int(m["done"]) for m in lines] == list(range(1, 9))  # 2 points x 2 agents x 2 seeds
    assert {m["total"] for m in lines} == {"8"}


@pytest.mark.parametrize("args", [["compare", "--quiet", "--jobs", "0"],
                                  ["trials", "gripper", "--quiet=yes"],
                                  ["run", "x.toml", "--quiet", "--loud"]])
def test_bad_flags_are_refused_with_exit_2(args):
    assert runner.invoke(app, args).exit_code == 2


def test_findings_rank_agents_and_state_their_learning_cost(compared):
    """Rows made by hand, so every kind of sentence is checked: the best agent first, a learning
    cost as the median over seeds, "never" when at least half the seeds never settled."""
    from hierarl.experiments.report import MainRow, compute_time, findings
    from hierarl.experiments.stats import Interval

    c = read_comparison(compared[1])
    timing = compute_time([])

    def row(key, est, half, costs, worst):
        return MainRow(key, len(costs), est, Interval(est, est - half, est + half, 0.95), worst,
                       0, tuple(costs), timing, worst)

    rows = [row("slow", 4.963, 0.02, [None, None, 9], 30.0), row("exact", 1.0, 0, [0] * 3, 1.0),
            row("learner", 1.07, 0.02, [45_751, 40_000, 50_000], 4.3)]
    said = [f.text for f in findings(c, rows, limit=6)]
    assert said[:3] == [
        "exact is optimal from trial 1 (final 1.000 [1.000, 1.000])",
        "learner ends at 1.070 [1.050, 1.090] after 45,751 primitive steps of learning",
        "slow ends at 4.963 [4.943, 4.983] and never stays at ≤ 1.5 (2 of 3 seeds never "
        "settled)"]
    assert len(findings(c, rows, limit=3)) == 3


def test_a_procedures_progress_lines_name_each_runs_seed_index(tmp_path):
    """A procedure's cells share the spec's seed and differ by seed index: the lines name the
    index (they said "seed 0" for every run)."""
    spec = tmp_path / "flow.toml"
    spec.write_text('procedure = "flow-shapes"\nname = "lines"\ntrials = 2\nblock = 1\n'
                    'budgets = [2]\nseeds = 2\ncontroller = false\n[world]\nn_cells = 100\n'
                    'episode_steps = 20\n[learners.q]\nshape = "gaussian"\n')
    result = runner.invoke(app, ["run", str(spec), "--out", str(tmp_path / "out"),
                                 "--backend", "sequential"])
    assert result.exit_code == 0, result.output
    lines = [m for m in map(PROGRESS.match, result.stderr.splitlines()) if m]
    assert sorted(m["what"] for m in lines) == ["q, seed 0", "q, seed 1"]
