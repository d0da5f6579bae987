"""The continuing-transfer procedure (Peterson et al. 2001): records, reproducibility, the
shared avoidance learner, the summary and its figure, the named configurations; the long
reproduction is marked slow. The engine-level properties (backends, resume, adding a method)
are tested for its published specs in tests/test_procedures.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from hierarl.errors import SpecError
from hierarl.experiments.procedures import (load_experiment, procedure_of, run_experiment,
                                            write_summary)
from hierarl.experiments.procedures.continuing_transfer import TransferCell

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
_SHORT = ("avoidance_steps=1000", "following_steps=1500", "block=500", "window=1")


def _spec(name: str = "peterson_2001.toml", *more: str):
    return load_experiment(EXPERIMENTS / name, [*_SHORT, *more])


def _run(spec, method: str, index: int = 0) -> tuple[dict, list[dict]]:
    records: list[dict] = []
    summary, _ = TransferCell.of(spec, method, index).execute(records)
    return summary, records


def test_a_short_run_records_every_method_and_is_reproducible():
    spec = _spec()
    assert set(spec.methods) == {"scratch", "direct", "memory-guided"}
    for method in spec.methods:
        summary, records = _run(spec, method)
        assert len(summary["following"]) == 3 and all(0 <= f <= 1 for f in summary["following"])
        assert 500 <= summary["steps_to_criterion"] <= 1500
        assert summary["censored"] == (summary["steps_to_criterion"] == 1500
                                       and summary["following"][-1] < 0.8)
        assert [r["phase"] for r in records] == ["avoidance"] * 2 + ["following"] * 3
        assert [r["following"] for r in records[2:]] == summary["following"]
        assert (summary, records) == _run(spec, method)
        assert summary != _run(spec, method, 1)[0]


def test_every_method_of_a_seed_transfers_from_the_same_avoidance_learner():
    spec = _spec()
    avoidance = {m: _run(spec, m)[0]["avoidance_following"] for m in spec.methods}
    assert len({tuple(v) for v in avoidance.values()}) == 1
    # the methods differ in how they use it (and in their own, named, streams)
    assert len({tuple(_run(spec, m)[0]["following"]) for m in spec.methods}) > 1


def test_summary_and_figure(tmp_path):
    spec = _spec("peterson_2001.toml", "seeds=2")
    run_experiment(spec, tmp_path, backend="sequential")
    summary = write_summary(spec, tmp_path)
    assert list(summary.data) == ["scratch", "direct", "memory-guided"]
    for r in summary.data.values():
        i = r["steps_to_criterion"]
        assert i["low"] <= i["mean"] <= i["high"] and i["n"] == 2 == len(r["per_seed"])
        assert r["paper"] and 0 <= r["final_following"] <= 1
    svg = next((tmp_path / "summary_figures").glob("*.svg")).read_text()
    assert svg.startswith("<svg") and "wall-following steps" in svg
    assert 'data-metric="memory-guided.steps_to_criterion"' in (tmp_path / "summary.html"
                                                                ).read_text()


@pytest.mark.slow
def test_in_the_10_room_every_method_learns_wall_following_and_direct_transfer_does_not_fail(
        tmp_path):
    """The measured finding (experiments/README): the paper's failure of direct transfer does
    not reproduce once copied Q functions keep their tiling."""
    spec = load_experiment(EXPERIMENTS / "peterson_2001.toml")
    run_experiment(spec, tmp_path, n_jobs=2)
    rows = write_summary(spec, tmp_path).data
    assert all(r["censored"] == 0 and r["final_following"] > 0.9 for r in rows.values())
    assert rows["direct"]["steps_to_criterion"]["mean"] <= \
        rows["scratch"]["steps_to_criterion"]["mean"]


@pytest.mark.slow
def test_in_the_regime_learning_from_scratch_takes_the_papers_tens_of_thousands_of_steps(
        tmp_path):
    """The calibration (experiments/README): with a noisy robot in the cluttered 30 x 30 room,
    scratch's median steps to the 50 % criterion over the first 3 seed indices is within the
    issue's band around the paper's 50,000, and its curves end well below the exact robot's
    ~90 % (~2.5 CPU-min)."""
    spec = load_experiment(EXPERIMENTS / "peterson_2001_regime.toml",
                           ["seeds=3", 'methods={scratch = {transfer = "scratch"}}'])
    run_experiment(spec, tmp_path, backend="sequential")
    row = write_summary(spec, tmp_path).data["scratch"]
    assert 40_000 <= sorted(row["per_seed"])[1] <= 60_000
    assert row["censored"] == 0 and 0.4 < row["final_following"] < 0.7


@pytest.mark.slow
def test_in_the_regime_neither_transfer_learns_faster_than_scratch(tmp_path):
    """The measured ordering (experiments/README, the regime's table): the paper's
    memory-guided < scratch < direct does not reproduce; both transfers take more steps to the
    criterion than learning from scratch, paired seed by seed. Pinned as a statistic over the
    spec's first 10 seed indices (the same cells as the table's, by named streams), not one
    run: each transfer's mean paired difference from scratch is positive (~14 CPU-min)."""
    spec = load_experiment(EXPERIMENTS / "peterson_2001_regime.toml", ["seeds=10"])
    run_experiment(spec, tmp_path, n_jobs=2)
    rows = write_summary(spec, tmp_path).data
    for method in ("direct", "memory-guided"):
        assert rows[method]["paired_difference"]["mean"] > 0, method
    assert rows["scratch"]["steps_to_criterion"]["median"] < min(
        rows[m]["steps_to_criterion"]["median"] for m in ("direct", "memory-guided"))


def test_the_named_configurations_and_bad_values():
    sparse = _spec("peterson_2001_sparse_walls.toml")
    assert (sparse.size, sparse.criterion, sparse.gamma) == (20.0, 0.5, 0.95)
    field = _spec("peterson_2001_obstacle_field.toml", "seeds=2")
    assert field.arena == "random"
    arenas = [field.world(k) for k in range(2)]
    assert arenas[0].seed != arenas[1].seed  # a field of its own per seed index
    assert [c.index for c in procedure_of(field).cells(field)] == [0, 1] * 3
    fresh = _spec("peterson_2001_obstacle_field.toml", "seed=99")
    assert fresh.world(0).seed != field.world(0).seed
    regime = _spec("peterson_2001_regime.toml")
    world = regime.world(0)
    assert (world.size, world.n_obstacles, world.sonar_range, world.turn_noise) == \
        (30.0, 27, 1.0, 30.0) and len(world.elements()) == 27
    assert regime.methods["memory-guided"].guide().selection == "greedy"
    summary, records = _run(regime, "memory-guided")
    assert (summary, records) == _run(regime, "memory-guided")  # noise from the seed streams
    for bad, field_name in (("arena=room-20", "arena"), ("following_steps=1700", "block"),
                            ("methods.x.transfer=copy", "transfer"), ("window=9", "window")):
        with pytest.raises(SpecError, match=field_name):
            _spec("peterson_2001.toml", bad)
