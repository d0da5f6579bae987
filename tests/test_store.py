"""The run store: run ids, durable run files, readers that survive damage, manifests, digests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hierarl.errors import HierarlError, SpecError
from hierarl.experiments.store import (SCHEMA, RunStore, RunWriter, package_versions,
                                       read_run, run_id)

CONFIG = {"world": "gripper", "agent": {"name": "obtain", "alpha": 0.3}, "trials": 3}


def _trial(i: int, **extra) -> dict:
    return {"trial": i, "steps": 10 + i, "efficiency": 1.0 + i / 10, "success": True,
            "start": {"x": float(i)}, "wall_seconds": 0.01 * i, **extra}


def _write(store_dir: Path, seed: int, trials: list[dict], *, config: dict = CONFIG,
           finish: bool = True) -> str:
    """Write one run (finished, or left as a killed process leaves it) and return its id."""
    rid = run_id(config, seed)
    writer = RunWriter(store_dir, rid, config, seed)
    for t in trials:
        writer.write_trial(t)
    if finish:
        writer.finish({"trials": len(trials)})
    return rid


# ------------------------------------------------------------------------------------ run ids

def test_run_id_is_stable_short_and_ignores_key_order():
    reordered = {"trials": 3, "agent": {"alpha": 0.3, "name": "obtain"}, "world": "gripper"}
    rid = run_id(CONFIG, 1)
    assert rid == run_id(reordered, 1) and len(rid) == 16
    assert run_id(CONFIG, 2) != rid
    assert run_id({**CONFIG, "trials": 4}, 1) != rid
    assert run_id({"n": np.int64(3)}, 0) == run_id({"n": 3}, 0)


def test_run_id_rejects_unserialisable_config():
    with pytest.raises(SpecError, match="JSON"):
        run_id({"world": object()}, 0)


def test_writer_rejects_unsafe_run_ids(tmp_path):
    with pytest.raises(SpecError, match="run id"):
        RunWriter(tmp_path, "../escape", CONFIG, 0)


# -------------------------------------------------------------------------------- round trip

def test_round_trip(tmp_path):
    trials = [_trial(i) for i in range(3)]
    rid = run_id(CONFIG, 7)
    with RunWriter(tmp_path, rid, CONFIG, 7) as writer:
        for t in trials:
            writer.write_trial(t)
        path = writer.finish({"final": 1.2})
    assert path == tmp_path / f"{rid}.jsonl" and not (tmp_path / f"{rid}.jsonl.part").exists()
    rec = read_run(path)
    assert rec.status == "complete" and rec.problem is None and rec.run_id == rid
    assert rec.trials == trials
    assert rec.config == CONFIG and rec.summary == {"final": 1.2}
    assert rec.header["schema"] == SCHEMA and rec.header["seed"] == 7
    assert rec.header["versions"] == package_versions()
    assert {"python", "hierarl", "numpy"} <= set(rec.header["versions"])
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [line["type"] for line in lines] == ["header", "trial", "trial", "trial", "footer"]
    assert lines[-1]["status"] == "complete"


def test_each_trial_is_on_disk_before_the_next(tmp_path):
    rid = run_id(CONFIG, 0)
    writer = RunWriter(tmp_path, rid, CONFIG, 0)
    writer.write_trial(_trial(0))
    rec = read_run(writer.part)  # read while the writer is still open
    assert rec.status == "partial" and rec.trials == [_trial(0)]
    writer.finish()


def test_numpy_values_in_records_are_written_as_plain_json(tmp_path):
    rid = _write(tmp_path, 0, [{"trial": np.int64(0), "efficiency": np.float64(1.5),
                                "success": np.bool_(True), "start": np.array([1.0, 2.0])}])
    assert read_run(tmp_path / f"{rid}.jsonl").trials == [
        {"trial": 0, "efficiency": 1.5, "success": True, "start": [1.0, 2.0]}]


def test_trial_records_may_not_claim_a_type(tmp_path):
    writer = RunWriter(tmp_path, "r", CONFIG, 0)
    with pytest.raises(SpecError, match="'type'"):
        writer.write_trial({"type": "footer"})


def test_a_finished_writer_refuses_more_lines(tmp_path):
    writer = RunWriter(tmp_path, "r", CONFIG, 0)
    writer.finish()
    with pytest.raises(HierarlError, match="complete"):
        writer.write_trial(_trial(0))


def test_unserialisable_config_leaves_no_file(tmp_path):
    with pytest.raises(SpecError, match="header"):
        RunWriter(tmp_path, "r", {"world": object()}, 0)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ damaged files

def test_part_file_truncated_mid_line_reads_as_partial(tmp_path):
    rid = _write(tmp_path, 0, [_trial(i) for i in range(3)], finish=False)
    part = tmp_path / f"{rid}.jsonl.part"
    data = part.read_bytes()
    part.write_bytes(data[:-15])  # cut the third trial line in the middle
    rec = read_run(part)
    assert rec.status == "partial" and "cut off" in rec.problem
    assert rec.trials == [_trial(0), _trial(1)] and rec.header["run_id"] == rid


@pytest.mark.parametrize("content", [b"", b'{"type": "hea', b"\xff\xfe garbage"])
def test_files_without_a_whole_header_never_raise(tmp_path, content):
    part = tmp_path / "abc.jsonl.part"
    part.write_bytes(content)
    rec = read_run(part)
    assert rec.status == "partial" and rec.header is None and rec.trials == []
    assert rec.run_id == "abc"


def test_garbled_line_in_the_middle_is_corrupt(tmp_path):
    rid = _write(tmp_path, 0, [_trial(i) for i in range(3)])
    path = tmp_path / f"{rid}.jsonl"
    lines = path.read_bytes().split(b"\n")
    lines[2] = b'{"type": "trial", "steps": 1'  # a whole (newline-terminated) garbled line
    path.write_bytes(b"\n".join(lines))
    rec = read_run(path)
    assert rec.status == "corrupt" and "line 3" in rec.problem
    assert rec.trials == [_trial(0)]


@pytest.mark.parametrize("edit, problem", [
    (lambda lines: lines[1:], "not the header"),  # header lost
    (lambda lines: [lines[0].replace(b'"schema":1', b'"schema":99')] + lines[1:], "schema 99"),
    (lambda lines: lines[:2] + lines[3:], "counts 3 trials"),  # a trial line lost
    (lambda lines: lines + [lines[-2]], "not the last"),  # a trial after the footer
    (lambda lines: lines[:2] + [b"[1, 2]"] + lines[2:], "line 3"),  # JSON, not a record
    (lambda lines: lines[:2] + [b'{"type": "mystery"}'] + lines[2:], "unknown type"),
])
def test_structural_damage_is_corrupt(tmp_path, edit, problem):
    rid = _write(tmp_path, 0, [_trial(i) for i in range(3)])
    path = tmp_path / f"{rid}.jsonl"
    lines = path.read_bytes().rstrip(b"\n").split(b"\n")
    path.write_bytes(b"\n".join(edit(lines)) + b"\n")
    rec = read_run(path)
    assert rec.status == "corrupt" and problem in rec.problem


def test_uncommitted_footer_is_still_partial(tmp_path):
    """Killed between the footer and the rename: the rename is the commit, so rerun it."""
    rid = _write(tmp_path, 0, [_trial(0)])
    done = tmp_path / f"{rid}.jsonl"
    done.rename(tmp_path / f"{rid}.jsonl.part")
    assert read_run(tmp_path / f"{rid}.jsonl.part").status == "partial"


# -------------------------------------------------------------------------------- failed runs

def test_exception_in_the_block_records_a_failed_run(tmp_path):
    rid = run_id(CONFIG, 3)
    with pytest.raises(FloatingPointError):
        with RunWriter(tmp_path, rid, CONFIG, 3) as writer:
            writer.write_trial(_trial(0))
            raise FloatingPointError("Q diverged")
    assert not (tmp_path / f"{rid}.jsonl").exists()
    rec = read_run(tmp_path / f"{rid}.failed.jsonl")
    assert rec.status == "failed" and rec.problem == "FloatingPointError: Q diverged"
    assert rec.trials == [_trial(0)] and rec.footer["error"] == rec.problem
    store = RunStore(tmp_path)
    assert store.status() == {rid: "failed"} and not store.complete(rid)


def test_interrupt_leaves_the_run_partial(tmp_path):
    rid = run_id(CONFIG, 3)
    with pytest.raises(KeyboardInterrupt):
        with RunWriter(tmp_path, rid, CONFIG, 3) as writer:
            writer.write_trial(_trial(0))
            raise KeyboardInterrupt
    assert RunStore(tmp_path).status() == {rid: "partial"}


def test_rerun_of_a_failed_run_supersedes_it(tmp_path):
    store = RunStore(tmp_path)
    rid = run_id(CONFIG, 3)
    RunWriter(tmp_path, rid, CONFIG, 3).fail("boom")
    rerun = RunWriter(tmp_path, rid, CONFIG, 3)
    assert store.status() == {rid: "partial"}  # the rerun in progress is the latest attempt
    rerun.finish()
    assert store.status() == {rid: "complete"}
    assert not (tmp_path / f"{rid}.failed.jsonl").exists()


# ------------------------------------------------------------------------ manifest and status

def test_manifest_and_status(tmp_path):
    store = RunStore(tmp_path / "sweep")
    ids = [run_id(CONFIG, seed) for seed in range(5)]
    store.write_manifest("alpha-sweep", ids, {"seeds": 5})
    assert store.read_manifest()["runs"] == ids
    assert store.status() == dict.fromkeys(ids, "pending")

    _write(store.directory, 0, [_trial(0), _trial(1)])
    _write(store.directory, 1, [_trial(0)], finish=False)
    RunWriter(store.directory, ids[2], CONFIG, 2).fail(ValueError("bad"))
    _write(store.directory, 3, [_trial(0)])
    (store.directory / f"{ids[3]}.jsonl").write_text("not json\n")
    assert store.status() == {ids[0]: "complete", ids[1]: "partial", ids[2]: "failed",
                              ids[3]: "corrupt", ids[4]: "pending"}
    assert list(store.status()) == ids  # sweep order
    assert [store.complete(r) for r in ids] == [True, False, False, False, False]
    assert [r.run_id for r in store.results()] == [ids[0]]
    assert store.record(ids[2]).problem == "ValueError: bad" and store.record(ids[4]) is None


def test_runs_outside_the_manifest_are_reported(tmp_path):
    store = RunStore(tmp_path)
    rid = _write(tmp_path, 9, [_trial(0)])
    assert store.read_manifest() is None and store.status() == {rid: "complete"}


def test_manifest_rewrite_is_idempotent_but_another_sweep_is_refused(tmp_path):
    store = RunStore(tmp_path)
    store.write_manifest("s", ["a", "b"], {"seeds": 2})
    store.write_manifest("s", ["a", "b"], {"seeds": 2})  # a resume
    with pytest.raises(SpecError, match="another sweep"):
        store.write_manifest("s", ["a", "b", "c"], {"seeds": 3})
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.json"]


def test_an_edited_manifest_of_the_same_sweep_replaces_it_but_not_another_sweeps(tmp_path):
    store = RunStore(tmp_path)
    store.write_manifest("s", ["a", "b"], {"seeds": 2})
    store.write_manifest("s", ["a", "b", "c"], {"seeds": 3}, edit=True)  # more seeds
    assert store.read_manifest()["runs"] == ["a", "b", "c"]
    with pytest.raises(SpecError, match="another sweep"):
        store.write_manifest("t", ["a"], {"seeds": 1}, edit=True)
    assert store.read_manifest()["sweep"] == "s"


def test_damaged_manifest_is_an_error_naming_it(tmp_path):
    (tmp_path / "manifest.json").write_text("{")
    with pytest.raises(SpecError, match="manifest.json"):
        RunStore(tmp_path).status()


# ------------------------------------------------------------------------------------ digests

def test_digest_is_order_independent_and_ignores_wall_times(tmp_path):
    runs = {seed: [_trial(i, info={"plan_seconds": 0.5, "nodes": i}) for i in range(3)]
            for seed in range(3)}
    for seed in (0, 1, 2):
        _write(tmp_path / "forward", seed, runs[seed])
    for seed in (2, 0, 1):
        slower = [{**t, "wall_seconds": 9.0, "info": {**t["info"], "plan_seconds": 2.0}}
                  for t in runs[seed]]
        _write(tmp_path / "shuffled", seed, slower)
    assert RunStore(tmp_path / "forward").digest() == RunStore(tmp_path / "shuffled").digest()


def test_digest_changes_when_a_trial_differs_and_ignores_incomplete_runs(tmp_path):
    for name, steps in (("a", 10), ("b", 11)):
        _write(tmp_path / name, 0, [_trial(0, steps=steps)])
    a, b = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    assert a.digest() != b.digest()
    before = a.digest()
    _write(a.directory, 1, [_trial(0)], finish=False)
    assert a.digest() == before


# ------------------------------------------------------------------------------- kill and rerun

def test_killed_run_restarts_fresh_and_finishes(tmp_path):
    store = RunStore(tmp_path)
    trials = [_trial(i) for i in range(4)]
    rid = _write(tmp_path, 5, trials[:2], finish=False)  # "crash": never finished or closed
    part = tmp_path / f"{rid}.jsonl.part"
    part.write_bytes(part.read_bytes()[:-7])  # and the last line was torn
    store.write_manifest("s", [rid], {})
    assert store.status() == {rid: "partial"} and not store.complete(rid)

    with RunWriter(tmp_path, rid, CONFIG, 5) as writer:
        for t in trials:
            writer.write_trial(t)
        writer.finish()
    assert store.status() == {rid: "complete"} and not part.exists()
    assert store.results()[0].trials == trials  # nothing of the dead attempt survives
    _write(tmp_path / "clean", 5, trials)
    assert store.digest() == RunStore(tmp_path / "clean").digest()
