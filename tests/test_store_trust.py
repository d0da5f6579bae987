"""A store that trusts only its own runs: foreign, duplicated and edited run files are reported
and never counted, and damage that used to crash the reader is reported instead."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hierarl.cli import app
from hierarl.experiments.results import group_results, store_problems, store_status
from hierarl.experiments.store import RunStore, RunWriter, read_run, run_id

OWN = {"label": "q", "agent": {"alpha": 0.3}, "trials": 2}
OTHER = {"label": "q", "agent": {"alpha": 0.9}, "trials": 2}  # same label: would share a row
SEEDS = (0, 1, 2)


def _trials(seed: int, efficiency: float) -> list[dict]:
    return [{"trial": i, "steps": 10, "efficiency": efficiency + seed, "success": True}
            for i in range(2)]


def _write(store_dir: Path, config: dict, seed: int, efficiency: float) -> Path:
    with RunWriter(store_dir, run_id(config, seed), config, seed) as writer:
        writer.write_trials(_trials(seed, efficiency))
        return writer.finish()


@pytest.fixture
def store(tmp_path) -> RunStore:
    """A complete three-seed sweep of OWN, with its manifest."""
    store = RunStore(tmp_path / "store")
    store.write_manifest("trust", [run_id(OWN, s) for s in SEEDS], {})
    for seed in SEEDS:
        _write(store.directory, OWN, seed, 1.0)
    return store


def _final(store: RunStore) -> tuple[int, float]:
    (result,) = group_results(store, block=1, last_blocks=1)
    return len(result.seeds), float(result.final.mean())


def _edit_line(path: Path, n: int, edit) -> None:
    """Rewrite line `n` (0-based) of a run file as `edit(record)` in the writer's spelling."""
    lines = path.read_text().splitlines()
    lines[n] = json.dumps(edit(json.loads(lines[n])), sort_keys=True, separators=(",", ":"))
    path.write_text("\n".join(lines) + "\n")


def test_a_clean_store_has_no_problems(store):
    assert _final(store) == (3, 2.0)
    assert store_problems(store) == [] and not store.audit().incomplete
    assert all(read_run(p).verified for p in store.directory.glob("*.jsonl"))


def test_a_foreign_run_copied_in_is_reported_and_not_counted(store, tmp_path):
    before = _final(store)
    other = _write(tmp_path / "elsewhere", OTHER, 3, 50.0)
    shutil.copy(other, store.directory / other.name)
    assert _final(store) == before  # the mean over seeds is unchanged
    assert [p.name for p, _ in store.audit().foreign] == [other.name]
    (line,) = store_problems(store)
    assert "1 foreign" in line and other.name in line and "manifest.json" in line
    assert store.audit().incomplete


@pytest.mark.parametrize("manifest", [True, False], ids=["manifest", "no-manifest"])
def test_a_duplicate_under_another_name_is_not_a_second_seed(store, manifest):
    if not manifest:
        store.manifest_path.unlink()
    copy = store.directory / "copy.jsonl"
    shutil.copy(store.directory / f"{run_id(OWN, 0)}.jsonl", copy)
    assert _final(store) == (3, 2.0)
    ((path, why),) = store.audit().foreign
    assert path == copy and ("manifest.json" in why if manifest else "file name" in why)


def test_a_listed_run_whose_header_is_another_config_is_foreign(store):
    path = store.directory / f"{run_id(OWN, 1)}.jsonl"
    _edit_line(path, 0, lambda h: {**h, "config": OTHER})  # run_id kept, config swapped
    rec = read_run(path)
    assert rec.status == "foreign" and "hash of its own config" in rec.problem
    assert _final(store) == (2, 2.0) and not store.complete(rec.run_id)  # a resume reruns it
    # counted as corrupt under the id (this manifest has no spec to name it), not as a "q" run
    rows = {r["configuration"]: r for r in store_status(store)}
    assert (rows["q"]["complete"], rows["q"]["corrupt"]) == (2, 0)
    assert rows[rec.run_id]["corrupt"] == 1 and "hash" in rows[rec.run_id]["last_error"]


def test_an_edited_trial_value_is_detected_and_not_counted(store):
    path = store.directory / f"{run_id(OWN, 2)}.jsonl"
    _edit_line(path, 1, lambda t: {**t, "efficiency": 0.5})
    rec = read_run(path)
    assert rec.status == "corrupt" and "SHA-256" in rec.problem
    assert _final(store) == (2, 1.5)
    (line,) = store_problems(store)
    assert "1 damaged" in line and path.name in line and "SHA-256" in line


def test_a_run_from_before_trial_digests_reads_as_complete_but_unverified(store):
    path = store.directory / f"{run_id(OWN, 0)}.jsonl"
    _edit_line(path, -1, lambda f: {k: v for k, v in f.items() if k != "trials_sha256"})
    rec = read_run(path)
    assert rec.status == "complete" and not rec.verified
    assert _final(store) == (3, 2.0)  # still counted
    (line,) = store_problems(store)
    assert "1 complete run file(s) unverified" in line and path.name in line
    assert not store.audit().incomplete


def _unreadable(path: Path, monkeypatch) -> None:
    """Reading `path` fails as a file without read permission does (also when run as root,
    whom chmod does not stop)."""
    real = Path.read_bytes

    def read_bytes(self: Path) -> bytes:
        if self == path:
            raise PermissionError(13, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)


def _directory(path: Path, monkeypatch) -> None:
    path.unlink()
    path.mkdir()


def _deeply_nested(path: Path, monkeypatch) -> None:
    header = path.read_text().splitlines()[0]
    path.write_text(header + "\n" + "[" * 200_000 + "]" * 200_000 + "\n")


@pytest.mark.parametrize("damage, words", [
    (_unreadable, "cannot be read (Permission denied)"),
    (_directory, "is a directory"),
    (_deeply_nested, "line 2 is not a JSON record")], ids=["unreadable", "directory", "nested"])
def test_damage_is_reported_not_raised(store, monkeypatch, damage, words):
    path = store.directory / f"{run_id(OWN, 1)}.jsonl"
    damage(path, monkeypatch)
    rec = read_run(path)
    assert rec.status == "corrupt" and words in rec.problem
    assert store.status()[run_id(OWN, 1)] == "corrupt"
    assert _final(store) == (2, 2.0)
    (line,) = store_problems(store)
    assert "1 damaged" in line and path.name in line and words in line


def test_status_prints_a_line_for_foreign_and_damaged_runs(store, tmp_path):
    other = _write(tmp_path / "elsewhere", OTHER, 3, 50.0)
    shutil.copy(other, store.directory / other.name)
    edited = store.directory / f"{run_id(OWN, 2)}.jsonl"
    _edit_line(edited, 1, lambda t: {**t, "efficiency": 0.5})
    (store.directory / f"{run_id(OWN, 0)}.jsonl").unlink()

    result = CliRunner().invoke(app, ["status", str(store.directory)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    foreign = [line for line in lines if "1 foreign run file(s)" in line]
    damaged = [line for line in lines if "1 damaged run file(s)" in line]
    missing = [line for line in lines if "1 run(s) of manifest.json missing" in line]
    assert len(foreign) == len(damaged) == len(missing) == 1
    assert other.name in foreign[0] and edited.name in damaged[0]
    assert f"{run_id(OWN, 0)}.jsonl" in missing[0]


def test_a_report_from_an_incomplete_store_says_so_at_its_top(tmp_path):
    from test_report import build_comparison  # the small comparison test_report builds

    runs = build_comparison(tmp_path / "comparison")
    main = RunStore(runs / "main")
    clean = CliRunner().invoke(app, ["report", str(runs), "--out", str(tmp_path / "clean")])
    assert clean.exit_code == 0, clean.output
    assert "Warning" not in (tmp_path / "clean" / "report.md").read_text()

    first = next(main.directory.glob("*.jsonl"))
    shutil.copy(first, main.directory / "copy.jsonl")
    result = CliRunner().invoke(app, ["report", str(runs), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "1 foreign run file(s)" in result.output and "copy.jsonl" in result.output
    top = (tmp_path / "r" / "report.md").read_text().split("## ", 1)[0]  # before any section
    assert "Warning: this report is built from stores that are incomplete" in top
    assert "copy.jsonl" in top
