"""`run_trials`, `block_means` and `TrialsResult` (records, summary, files on disk)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hierarl as hr
from hierarl import Activity, HierarchicalQ, SpecError, TrialsResult, block_means
from hierarl.examples import obtain
from hierarl.experiments.callbacks import OnTrial

RECORD_FIELDS = {"trial", "seed", "start", "steps", "decisions", "goal", "min_steps",
                 "efficiency", "success", "invocations", "wall_seconds"}


@pytest.fixture(scope="module")
def result() -> TrialsResult:
    world = hr.GripperBlock()
    return hr.run_trials(world, obtain(world), trials=60, seed=4,
                         spec=hr.QSpec(approximator=hr.LinearLMS), max_steps=400,
                         config={"label": "test run"})


# ------------------------------------------------------------------------------------ records


def test_records_have_the_documented_fields(result):
    world = hr.GripperBlock()
    assert len(result.records) == 60
    for i, r in enumerate(result.records):
        assert set(r) == RECORD_FIELDS
        assert r["trial"] == i and r["seed"] == 4
        assert list(r["start"]) == world.space.names
        start = tuple(r["start"][n] for n in world.space.names)
        assert r["goal"] == {"gripping": 1.0, "block_elevation": 20.0}
        assert r["min_steps"] == world.min_steps(start, r["goal"])
        assert isinstance(r["success"], bool)
        assert 0 <= r["steps"] <= 400 and r["decisions"] >= r["steps"]
        charged = r["steps"] if r["success"] else 400
        assert r["efficiency"] == pytest.approx(charged / r["min_steps"])
        assert r["invocations"]["Obtain"] >= 1
        assert set(r["invocations"]) <= set(hr.Hierarchy(obtain(world), world).activities)
        assert r["wall_seconds"] >= 0


def test_on_trial_sees_every_record_as_it_is_made(world, fast_spec):
    seen = []
    res = hr.run_trials(world, obtain(world), trials=7, seed=0, spec=fast_spec, max_steps=200,
                        callback=OnTrial(seen.append))
    assert seen == res.records


def test_config_describes_the_run(result):
    cfg = result.config
    assert cfg["agent"] == "Obtain" and cfg["executor"] == "persistent"
    assert cfg["seed"] == 4 and cfg["trials"] == 60 and cfg["max_steps"] == 400
    assert cfg["world"] == "gripper"
    assert cfg["world_config"] == repr(hr.GripperBlock())
    assert cfg["spec"]["approximator"] == "LinearLMS"
    assert cfg["label"] == "test run"
    json.dumps(cfg)


def test_a_start_already_at_the_goal_is_efficiency_one(world, fast_spec):
    """A root whose goal holds at every start: no steps, min_steps 0, efficiency 1."""
    root = Activity("Open", goal={world.space.gripping: -1}, operators=world.effectors)
    res = hr.run_trials(world, root, trials=3, seed=0, spec=fast_spec)
    for r in res.records:
        assert (r["steps"], r["min_steps"], r["efficiency"], r["success"]) == (0, 0, 1.0, True)


@pytest.mark.parametrize("trials", [0, -5, 2.5, True])
def test_bad_trials_is_a_spec_error(world, trials):
    with pytest.raises(SpecError) as e:
        hr.run_trials(world, obtain(world), trials=trials)
    assert "trials" in str(e.value) and repr(trials) in str(e.value)


def test_bad_executor_is_a_spec_error_listing_the_valid_ones(world):
    with pytest.raises(SpecError) as e:
        hr.run_trials(world, obtain(world), trials=1, executor="greedy")
    msg = str(e.value)
    assert "'greedy'" in msg and "persistent" in msg and "stepwise" in msg


def test_bad_max_steps_is_a_spec_error(world):
    with pytest.raises(SpecError, match="max_steps"):
        hr.run_trials(world, obtain(world), trials=1, max_steps=0)


# -------------------------------------------------------------------------------- block means


def test_block_means_examples():
    assert block_means([1, 2, 3, 4, 5], 2) == [1.5, 3.5, 5.0]
    assert block_means([2.0] * 6, 3) == [2.0, 2.0]
    assert block_means([1, 2, 3], 10) == [2.0]
    assert block_means([], 5) == []


@pytest.mark.parametrize("block", [0, -1])
def test_block_means_rejects_bad_block_sizes(block):
    with pytest.raises(SpecError, match="block"):
        block_means([1.0, 2.0], block)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.5, 100.0), min_size=1, max_size=60), st.integers(1, 20))
def test_block_means_invariants(values, block):
    means = block_means(values, block)
    assert len(means) == math.ceil(len(values) / block)
    for k, m in enumerate(means):
        chunk = values[k * block:(k + 1) * block]
        assert min(chunk) - 1e-9 <= m <= max(chunk) + 1e-9
    sizes = [len(values[k * block:(k + 1) * block]) for k in range(len(means))]
    assert np.dot(means, sizes) / len(values) == pytest.approx(np.mean(values))


def test_efficiency_curve_and_summary(result):
    curve = result.efficiency_curve(block=20)
    assert curve == block_means(result.efficiencies, 20) and len(curve) == 3
    s = result.summary(block=20, last_blocks=2)
    assert s["blocks"] == curve
    assert s["final_block_mean"] == curve[-1]
    assert s["last_blocks_mean"] == pytest.approx(np.mean(curve[-2:]))
    assert s["trials"] == 60 and s["successes"] == sum(r["success"] for r in result.records)
    assert s["primitive_steps"] == sum(r["steps"] for r in result.records) == result.primitive_steps
    assert s["steps_per_second"] == pytest.approx(s["primitive_steps"] / s["wall_seconds"])


# ---------------------------------------------------------------------------------- writing


def test_write_produces_the_documented_files(result, tmp_path):
    out = result.write(tmp_path / "run", block=20)
    assert out == tmp_path / "run"

    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 60
    for i, line in enumerate(lines):
        rec = json.loads(line)
        assert {"trial", "steps", "min_steps", "efficiency", "success"} <= set(rec)
        assert rec["trial"] == i
        assert rec["steps"] == result.records[i]["steps"]
        assert rec["efficiency"] == pytest.approx(result.records[i]["efficiency"])

    summary = json.loads((out / "summary.json").read_text())
    for key in ("blocks", "final_block_mean", "primitive_steps", "wall_seconds",
                "steps_per_second", "config"):
        assert key in summary
    assert summary["blocks"] == pytest.approx(result.efficiency_curve(20))
    assert summary["primitive_steps"] == result.primitive_steps
    assert summary["config"]["agent"] == "Obtain"

    svg = (out / "efficiency.svg").read_bytes()
    assert svg.lstrip().startswith(b"<?xml") or svg.lstrip().startswith(b"<svg")
    assert b"<svg" in svg and svg.rstrip().endswith(b"</svg>")
    png = (out / "efficiency.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000


def test_write_creates_nested_directories_and_overwrites(result, tmp_path):
    target = tmp_path / "a" / "b"
    result.write(target)
    result.write(target)  # a second write replaces, never appends
    assert len((target / "trials.jsonl").read_text().splitlines()) == 60


# ------------------------------------------------------------------------- checkpointed runs


def test_a_resumed_run_continues_exactly_as_the_uninterrupted_one(tmp_path, fast_spec):
    from hierarl.experiments import TrialRun

    def make():
        world = hr.GripperBlock()
        return TrialRun(world, HierarchicalQ(obtain(world), fast_spec), trials=12, seed=9,
                        max_steps=300)

    whole = make()
    while not whole.done:
        whole.step()
    part = make()
    for _ in range(5):
        part.step()
    part.save(tmp_path / "run.ckpt")
    resumed = TrialRun.load(tmp_path / "run.ckpt")
    while not resumed.done:
        resumed.step()
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa
    assert strip(resumed.records) == strip(whole.records)
    assert len(resumed.result().records) == 12


class _Killed(Exception):
    """What a test raises from a callback to stop a run as a kill would."""


def test_a_run_killed_after_a_checkpoint_by_the_clock_resumes_to_the_same_records(
        tmp_path, fast_spec):
    """Checkpoints by elapsed time on a fake clock (12 s per trial, a save due every 30 s,
    none by count): saved at trials 3, 6, 9; killed at trial 11, the run resumes from
    trial 9 and ends exactly as the uninterrupted run."""
    from hierarl.experiments import TrialRun
    from hierarl.experiments.callbacks import CallbackList, Checkpoint

    def make():
        world = hr.GripperBlock()
        return TrialRun(world, HierarchicalQ(obtain(world), fast_spec), trials=14, seed=5,
                        max_steps=300)

    clock = {"now": 100.0}
    saved: list[int] = []

    def tick(record):
        clock["now"] += 12.0
        if record["trial"] == 10:
            raise _Killed

    path = tmp_path / "run.ckpt"
    checkpoint = Checkpoint(path, every=1000, seconds=30.0, clock=lambda: clock["now"])
    watch = OnTrial(lambda r: saved.append(len(TrialRun.load(path).records))
                    if path.exists() else None)
    killed = make()
    with pytest.raises(_Killed):
        killed.run(CallbackList([OnTrial(tick), checkpoint, watch]))
    assert sorted(set(saved)) == [3, 6, 9]
    resumed = TrialRun.load(path)
    assert len(resumed.records) == 9
    resumed.run()
    whole = make()
    whole.run()
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa
    assert strip(resumed.records) == strip(whole.records)


@pytest.mark.parametrize("seconds", [0, -1.0, float("nan"), float("inf"), True, "30"])
def test_checkpoint_seconds_must_be_a_positive_number(tmp_path, seconds):
    from hierarl.experiments.callbacks import Checkpoint

    with pytest.raises(SpecError, match="checkpoint seconds"):
        Checkpoint(tmp_path / "c", seconds=seconds)


def test_a_checkpoint_leaves_the_mapped_state_memo_out_and_compresses(tmp_path, fast_spec):
    """The memo (a cache) is not in the file: the loaded run's memos are empty, the file is
    smaller than the memo alone pickled, and the resumed run maps states as before."""
    import pickle

    from hierarl.experiments import TrialRun

    world = hr.GripperBlock()
    run = TrialRun(world, HierarchicalQ(obtain(world), fast_spec), trials=30, seed=1)
    for _ in range(20):
        run.step()
    memos = [node.mapped._memo for node in run.agent.nodes.values()]
    held = sum(map(len, memos))
    assert held > 100
    run.save(tmp_path / "run.ckpt")
    assert (tmp_path / "run.ckpt").read_bytes()[:2] == b"\x1f\x8b"  # gzip
    assert (tmp_path / "run.ckpt").stat().st_size < len(pickle.dumps(memos))
    loaded = TrialRun.load(tmp_path / "run.ckpt")
    assert all(node.mapped._memo == {} for node in loaded.agent.nodes.values())
    for node, theirs in zip(run.agent.nodes.values(), loaded.agent.nodes.values()):
        for (state, goal), x in list(node.mapped._memo.items())[:20]:
            assert np.array_equal(theirs.mapped.map(state, goal), x)
    assert sum(map(len, memos)) == held  # saving leaves the live run's memos alone


def test_loading_something_else_is_a_spec_error(tmp_path):
    import pickle

    from hierarl.experiments import TrialRun

    (tmp_path / "x.ckpt").write_bytes(pickle.dumps({"not": "a run"}))
    with pytest.raises(SpecError):
        TrialRun.load(tmp_path / "x.ckpt")
