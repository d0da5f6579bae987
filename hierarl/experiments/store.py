"""The run store: one JSONL file per run, durable as it grows, so a killed sweep loses no
finished run and can be resumed.

A run file is a header line (schema version, run id, the full config, seed, package versions),
one line per trial, and a footer line with the status. It is written as `<run_id>.jsonl.part`,
each line flushed and fsynced as soon as it is made, and renamed only once its footer is on
disk: the rename is the commit, so `<run_id>.jsonl` exists only for a complete run, and a
`.part` file is at most partial however far it got. A run that raised is renamed to
`<run_id>.failed.jsonl` with its error in the footer, so that `--resume` reruns it while
`hierarl status` can still show why it failed.

The run id is a hash of the config and the seed, so the same run in any sweep, on any backend,
has the same file, and a resumed sweep finds the runs it already finished. A manifest per sweep
(`manifest.json`, written before the first run starts) lists every run, so that runs not yet
started show as pending rather than being silently absent.

Readers never trust a file to be whole: a torn last line (the process was killed mid-write)
reads as partial, anything else out of place (a garbled line, a missing header, a trial count
that disagrees with the footer, an unreadable file or a directory under a run's name) as
corrupt, and neither raises.

Nor do they trust a file to be this store's. The footer carries the SHA-256 of the trial lines
as written, so a trial edited afterwards makes the run corrupt. A header whose `run_id` is not
its file's name, or (for runs with that digest) not the hash of its own config and seed, makes
the run foreign: a copy of another run, or of another configuration's. In a store with a
manifest only the manifest's runs are read; any other run file is reported by `audit` as
foreign and never counted. Runs written before the digest existed read as complete but
unverified (`RunRecord.verified` is False): their headers' config was not always the one
hashed, so neither check can be made, and refusing them would orphan every older store.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import re
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

from hierarl.errors import HierarlError, SpecError
from hierarl.experiments.rundir import commit, create_new, write_atomic

__all__ = ["SCHEMA", "RunStatus", "StoreStatus", "RunRecord", "RunWriter", "RunStore",
           "StoreAudit",
           "run_id", "read_run", "package_versions"]

SCHEMA = 1
"""Version of the run-file and manifest layout; readers reject any other as corrupt."""

RunStatus = Literal["complete", "partial", "failed", "corrupt", "foreign"]
StoreStatus = Literal["complete", "partial", "failed", "corrupt", "foreign", "pending"]

_MANIFEST = "manifest.json"
_COMPLETE, _PART, _FAILED = ".jsonl", ".jsonl.part", ".failed.jsonl"
_RUN_ID = re.compile(r"[0-9A-Za-z_-]+")  # no dots: the id is everything before the first one
_VERSIONED = ("hierarl", "numpy", "scipy", "scikit-learn", "networkx", "pymunk", "pydantic")


# ------------------------------------------------------------------------------ serialisation

def _plain(value: Any) -> Any:
    """numpy scalars and arrays as Python values, so records built with numpy still serialise
    (and hash like the equal Python values)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} {value!r} is not JSON-serialisable")


def _canonical(obj: Any) -> str:
    """One spelling per value (sorted keys, no spaces), so hashes do not depend on dict order."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      default=_plain)


def _check_run_id(rid: str) -> str:
    """Run ids become file names; refuse anything that could leave the store or be misparsed."""
    if not isinstance(rid, str) or not _RUN_ID.fullmatch(rid):
        raise SpecError(f"run id {rid!r} is invalid; a run id is letters, digits, '_' and '-'")
    return rid


def run_id(config: dict, seed: int) -> str:
    """A short stable id for a run: the first 16 hex digits of the SHA-256 of the canonical JSON
    of config and seed. Equal configs (in any key order) with equal seeds get equal ids."""
    try:
        text = _canonical({"config": config, "seed": seed})
    except (TypeError, ValueError) as e:
        raise SpecError(f"run config is not JSON-serialisable: {e}") from None
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.cache
def package_versions() -> dict[str, str]:
    """Python's and the result-affecting packages' versions, recorded in every header so a
    result can be traced to the software that made it (uninstalled packages are left out)."""
    versions = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


# ---------------------------------------------------------------------------------- reading

@dataclass(frozen=True)
class RunRecord:
    """What a run file holds, however much of it survived.

    `trials` are the records as they were passed to `RunWriter.write_trial` (every whole trial
    line before the first problem); `problem` says why the run is not complete — the failed
    run's error, or what is wrong with the file — and is None for a complete run. `verified`
    is whether the footer's SHA-256 of the trial lines was there and matched (False for a run
    written before footers carried it, and for any run without a footer).
    """

    path: Path
    run_id: str
    status: RunStatus
    header: dict | None
    trials: list[dict]
    footer: dict | None
    problem: str | None = None
    verified: bool = False

    @property
    def config(self) -> dict | None:
        return self.header["config"] if self.header else None

    @property
    def summary(self) -> Any:
        return self.footer.get("summary") if self.footer else None


def _parse_line(raw: bytes) -> dict | None:
    """A line as a dict with a `type`, or None when it is not one (garbled, torn, not UTF-8)."""
    try:
        obj = json.loads(raw)
    # JSONDecodeError and UnicodeDecodeError are ValueErrors; a deeply nested line recurses
    except (ValueError, RecursionError):
        return None
    return obj if isinstance(obj, dict) and "type" in obj else None


_Scan = tuple[RunStatus, "dict | None", "list[dict]", "dict | None", "str | None", bool]


def _scan(lines: list[bytes], torn: bool) -> _Scan:
    """Status, header, trials, footer, problem and verified of a run file's lines.

    `torn` is whether the last line lacks its newline: only that line may fail to parse and
    still mean "killed mid-write" (partial) rather than "damaged" (corrupt).
    """
    header: dict | None = None
    trials: list[dict] = []
    digest = hashlib.sha256()  # of the trial lines as written, to check the footer's
    for n, raw in enumerate(lines, start=1):
        obj = _parse_line(raw)
        if obj is None:
            if torn and n == len(lines):
                return "partial", header, trials, None, f"line {n} was cut off mid-write", False
            return "corrupt", header, trials, None, f"line {n} is not a JSON record", False
        kind = obj.pop("type")
        if n == 1:
            if kind != "header":
                return ("corrupt", None, trials, None, f"line 1 is a {kind!r} line, not the "
                        f"header", False)
            if obj.get("schema") != SCHEMA:
                return ("corrupt", None, trials, None,
                        f"schema {obj.get('schema')!r} is not supported (this hierarl reads "
                        f"schema {SCHEMA})", False)
            header = obj
        elif kind == "trial":
            trials.append(obj)
            digest.update(raw + b"\n")
        elif kind == "footer":
            return _close(obj, n, len(lines), header, trials, digest.hexdigest())
        else:
            return "corrupt", header, trials, None, f"line {n} has unknown type {kind!r}", False
    return "partial", header, trials, None, "the run has no footer (it was interrupted)", False


def _close(footer: dict, n: int, total: int, header: dict | None, trials: list[dict],
           digest: str) -> _Scan:
    """Judge a run by its footer (on line `n` of `total`): it must be last, count the trials
    read, match their SHA-256 `digest` where it records one, and carry a known status."""
    def corrupt(problem: str) -> _Scan:
        return "corrupt", header, trials, footer, problem, False

    if n != total:
        return corrupt(f"the footer on line {n} is not the last line")
    if footer.get("trials") != len(trials):
        return corrupt(f"the footer counts {footer.get('trials')!r} trials, the file holds "
                       f"{len(trials)}")
    recorded = footer.get("trials_sha256")
    if recorded is not None and recorded != digest:
        return corrupt("its trial lines do not match the footer's SHA-256 (a trial was "
                       "changed after it was written)")
    verified = recorded is not None
    status = footer.get("status")
    if status == "complete":
        return "complete", header, trials, footer, None, verified
    if status == "failed":
        return "failed", header, trials, footer, str(footer.get("error")), verified
    return corrupt(f"the footer has unknown status {status!r}")


def _foreign(name: str, header: dict, verified: bool) -> str | None:
    """Why a run file with this header is not the run its file `name` says, or None: its
    header's `run_id` must be the name's, and (where the run is verified, so written by a
    hierarl whose header holds exactly the config it hashed) the hash of its config and seed."""
    rid = header.get("run_id")
    if rid != name:
        return f"its header's run_id {rid!r} is not its file name's {name!r} (a copied run?)"
    if verified:
        try:
            expected = run_id(header.get("config"), header.get("seed"))
        except SpecError:
            expected = None
        if expected != rid:
            return (f"its header's run_id {rid!r} is not the hash of its own config and seed "
                    f"({expected!r}); the header was edited or written for another run")
    return None


def read_run(path: "str | Path") -> RunRecord:
    """Read a run file without trusting it: never raises on truncated or garbled contents.

    A `.part` file is at most partial even with a footer (the process died between writing the
    footer and the rename, which is the commit), so that a resumed sweep reruns it.
    """
    path = Path(path)
    name = path.name.split(".", 1)[0]
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        return RunRecord(path, name, "corrupt", None, [], None, "it is a directory, not a run file")
    except OSError as e:  # unreadable (permissions, I/O error): damage to report, not raise
        return RunRecord(path, name, "corrupt", None, [], None,
                         f"it cannot be read ({e.strerror or type(e).__name__})")
    lines = data.split(b"\n")
    torn = lines[-1] != b""
    if not torn:
        lines.pop()
    status, header, trials, footer, problem, verified = _scan(lines, torn)
    if header is not None and status != "corrupt":
        why = _foreign(name, header, verified)
        if why is not None:
            status, problem, verified = "foreign", why, False
    if path.name.endswith(_PART) and status in ("complete", "failed"):
        status, problem = "partial", "the run was not committed (its file is still .part)"
    rid = header.get("run_id") if header else None
    return RunRecord(path, rid if isinstance(rid, str) else name,
                     status, header, trials, footer, problem, verified)


# ---------------------------------------------------------------------------------- writing

class RunWriter:
    """Writes one run's file line by line, each line durable before the next trial starts.

    Use as a context manager; end with `finish(summary)` or `fail(error)`. An exception out of
    the block records the run as failed; leaving it otherwise (or a KeyboardInterrupt) leaves
    the `.part` file partial, exactly as a kill would. A new writer for the same run id starts
    the file afresh, so a rerun never appends to a dead attempt.
    """

    def __init__(self, store_dir: "str | Path", run_id: str, config: dict, seed: int) -> None:
        self.run_id = _check_run_id(run_id)
        self.store_dir = Path(store_dir)
        self.store_dir.mkdir(parents=True, exist_ok=True)
        self.part = self.store_dir / (run_id + _PART)
        self.trials = 0
        self._digest = hashlib.sha256()  # of the trial lines, for the footer: edits show
        self.status: Literal["writing", "complete", "failed", "abandoned"] = "writing"
        # a new file: whatever a dead attempt (or a planted link) left under the name is
        # replaced, and the write never follows a link
        self._file = create_new(self.part)
        try:
            self._line({"type": "header", "schema": SCHEMA, "run_id": run_id, "config": config,
                        "seed": seed, "versions": package_versions()})
        except BaseException:  # an unwritable config must not leave a headerless run behind
            self._file.close()
            self.part.unlink()
            raise

    def __repr__(self) -> str:
        return f"RunWriter({str(self.store_dir)!r}, {self.run_id!r})  # {self.status}"

    def __enter__(self) -> "RunWriter":
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self.status != "writing":
            return
        if isinstance(exc, Exception):
            self.fail(exc)
        else:
            self._file.close()
            self.status = "abandoned"

    def _line(self, obj: dict) -> None:
        self._lines([obj])

    def _lines(self, objs: list[dict]) -> bytes:
        """Append records, one line each, then flush and fsync once, so a kill tears at most
        the last line written; returns the bytes written."""
        if self.status != "writing":
            raise HierarlError(f"run {self.run_id!r} is {self.status}; nothing more can be "
                               f"written to it (start a new RunWriter to rerun it)")
        data = []
        for obj in objs:
            try:
                data.append(_canonical(obj).encode() + b"\n")
            except (TypeError, ValueError) as e:
                raise SpecError(f"run {self.run_id!r}: {obj['type']} is not JSON-serialisable: "
                                f"{e}") from None
        written = b"".join(data)
        self._file.write(written)
        self._file.flush()
        os.fsync(self._file.fileno())
        return written

    def write_trial(self, record: dict) -> None:
        """Append one trial record (a `TrialRun.step` record, or any JSON-able dict), durable
        before this returns: for a run written as it is computed."""
        self.write_trials([record])

    def write_trials(self, records: list[dict]) -> None:
        """Append trial records with one fsync: for a run computed elsewhere (a sweep worker)
        whose records arrive together, where only the commit needs to be durable."""
        for record in records:
            if "type" in record:
                raise SpecError(f"run {self.run_id!r}: a trial record may not have a 'type' "
                                f"key (the store uses it to tell header, trials and footer "
                                f"apart)")
        self._digest.update(self._lines([{"type": "trial", **record} for record in records]))
        self.trials += len(records)

    def _end(self, footer: dict, suffix: str) -> Path:
        self._line({"type": "footer", "trials": self.trials,
                    "trials_sha256": self._digest.hexdigest(), **footer})
        self._file.close()
        self.status = footer["status"]
        target = self.store_dir / (self.run_id + suffix)
        commit(self.part, target)
        return target

    def finish(self, summary: Any = None) -> Path:
        """Write the complete footer and commit the run; a stale failed file of an earlier
        attempt is removed, so the store holds one verdict per run."""
        target = self._end({"status": "complete", "summary": summary}, _COMPLETE)
        (self.store_dir / (self.run_id + _FAILED)).unlink(missing_ok=True)
        return target

    def fail(self, error: "BaseException | str") -> Path:
        """Write a failed footer with the error text and move the run aside as failed."""
        text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
        return self._end({"status": "failed", "error": text}, _FAILED)


# ------------------------------------------------------------------------------------ store

class RunStore:
    """A directory of run files and the manifest of the sweep that writes them.

    `read_once`: parse each run file once for the life of this object, for a reader that asks
    for the same runs many times while nothing writes them (a comparison's report read every
    file about ten times, and parsing them was half of its time). A file that changes on
    disk (another size, modification time or inode: a commit renames a new file in) is read
    again; an edit in place within one tick of the file system's clock would not be seen, so
    a store that is being written is read without it (the default).
    """

    def __init__(self, directory: "str | Path", *, read_once: bool = False) -> None:
        self.directory = Path(directory)
        self._read: dict[Path, tuple[tuple[int, int, int], RunRecord]] | None = (
            {} if read_once else None)

    def __repr__(self) -> str:
        return f"RunStore({str(self.directory)!r})"

    @property
    def manifest_path(self) -> Path:
        return self.directory / _MANIFEST

    def write_manifest(self, sweep_name: str, run_ids: list[str], spec: dict, *,
                       edit: bool = False) -> Path:
        """Record the sweep's runs before the first starts (atomically). Writing the same
        manifest again (a resume) is fine; a different one is refused, so that one store never
        mixes two sweeps' runs -- unless `edit` is true and the manifest is of the same sweep
        (a resumed experiment with more seeds, or another entry): it then replaces the old one,
        every run of both keeps its file, and runs the new manifest no longer lists are
        reported as not this store's (`audit`) and never counted."""
        manifest = {"schema": SCHEMA, "sweep": sweep_name,
                    "runs": [_check_run_id(r) for r in run_ids], "spec": spec}
        text = json.dumps(manifest, indent=2, default=_plain) + "\n"  # the spec's own order
        existing = self.read_manifest()
        edited = edit and existing is not None and existing.get("sweep") == sweep_name
        if existing is not None and existing != json.loads(text) and not edited:
            raise SpecError(f"{self.manifest_path} holds another sweep "
                            f"({existing.get('sweep')!r}, {len(existing.get('runs', []))} runs); "
                            f"write this one to another directory")
        self.directory.mkdir(parents=True, exist_ok=True)
        write_atomic(self.manifest_path, text)
        return self.manifest_path

    def read_manifest(self) -> dict | None:
        """The manifest, or None if no sweep has written one here."""
        try:
            manifest = json.loads(self.manifest_path.read_text())
        except FileNotFoundError:
            return None
        except (ValueError, RecursionError) as e:
            raise SpecError(f"{self.manifest_path} is not a hierarl manifest: {e}") from None
        except OSError as e:
            raise SpecError(f"{self.manifest_path} cannot be read "
                            f"({e.strerror or type(e).__name__})") from None
        if not isinstance(manifest, dict) or manifest.get("schema") != SCHEMA or \
                not isinstance(manifest.get("runs"), list):
            raise SpecError(f"{self.manifest_path} is not a schema-{SCHEMA} hierarl manifest")
        return manifest

    def _latest(self, rid: str) -> Path | None:
        """The file of the run's latest attempt: committed beats in progress beats failed (a
        `.part` beside a failed file is a rerun of it)."""
        for suffix in (_COMPLETE, _PART, _FAILED):
            path = self.directory / (rid + suffix)
            if path.exists():
                return path
        return None

    def record(self, rid: str) -> RunRecord | None:
        """The run's latest attempt, or None if it has not started."""
        path = self._latest(_check_run_id(rid))
        if path is None:
            return None
        if self._read is None:
            return read_run(path)
        try:
            stat = path.stat()
        except OSError:
            return read_run(path)  # it says what is wrong
        key = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
        seen = self._read.get(path)
        if seen is None or seen[0] != key:
            seen = self._read[path] = (key, read_run(path))
        return seen[1]

    def _run_files(self) -> list[Path]:
        """Every entry of the directory named like a run file, sorted (a missing directory has
        none)."""
        try:
            return sorted(p for p in self.directory.iterdir()
                          if p.name.endswith((_COMPLETE, _PART)))
        except OSError:
            return []

    def _run_ids(self) -> list[str]:
        """The runs this store counts: the manifest's in sweep order, or, in a store without a
        manifest (the shaping and curriculum runners write none), every run file's, sorted.
        A store with a manifest never reads another file: a run copied in from elsewhere must
        not change its results (`audit` reports them as foreign)."""
        manifest = self.read_manifest()
        if manifest is not None:
            return [str(r) for r in manifest["runs"]]
        return sorted({p.name.split(".", 1)[0] for p in self._run_files()})

    def _records(self) -> dict[str, RunRecord | None]:
        return {rid: self.record(rid) for rid in self._run_ids()}

    def status(self) -> dict[str, StoreStatus]:
        """Every run's status; a run in the manifest with no file yet is "pending"."""
        return {rid: rec.status if rec else "pending" for rid, rec in self._records().items()}

    def complete(self, rid: str) -> bool:
        """Whether the run is committed and whole, so a resumed sweep may skip it."""
        rec = self.record(rid)
        return rec is not None and rec.status == "complete"

    def results(self) -> list[RunRecord]:
        """The complete runs, in sweep order."""
        return [rec for rec in self._records().values() if rec and rec.status == "complete"]

    def audit(self) -> "StoreAudit":
        """What keeps this store's results from being the whole sweep: runs missing, partial,
        failed, foreign or damaged, and complete runs that could not be verified. Never raises
        on a damaged run file (a damaged manifest is a `SpecError`)."""
        counted = self._run_ids()
        records = {rid: self.record(rid) for rid in counted}
        listed = set(counted) if self.read_manifest() is not None else None
        by_status: dict[str, list[RunRecord]] = {}
        for rec in records.values():
            if rec is not None:
                by_status.setdefault(rec.status, []).append(rec)
        foreign = [(rec.path, rec.problem or "") for rec in by_status.get("foreign", [])]
        if listed is not None:
            foreign += [(p, "its run is not listed in manifest.json (not counted)")
                        for p in self._run_files() if p.name.split(".", 1)[0] not in listed]
        return StoreAudit(
            directory=self.directory,
            missing=[rid for rid, rec in records.items() if rec is None],
            partial=[(r.path, r.problem or "") for r in by_status.get("partial", [])],
            failed=[(r.path, r.problem or "") for r in by_status.get("failed", [])],
            foreign=sorted(foreign),
            damaged=[(r.path, r.problem or "") for r in by_status.get("corrupt", [])],
            unverified=[r.path for r in by_status.get("complete", []) if not r.verified])

    def digest(self) -> str:
        """SHA-256 over every complete run's trial records, wall-clock fields (`*_seconds`)
        left out and runs ordered by id: equal for equal results however and in whatever order
        the runs were computed."""
        runs = sorted((rec.run_id, [_without_wall(t) for t in rec.trials])
                      for rec in self.results())
        return hashlib.sha256(_canonical(runs).encode()).hexdigest()


@dataclass(frozen=True)
class StoreAudit:
    """`RunStore.audit`: run ids with no file yet (`missing`), and (file, what is wrong) for
    partial, failed, foreign and damaged (corrupt) runs; `unverified` are complete runs
    written before footers carried a SHA-256 of their trials (counted, but not checkable)."""

    directory: Path
    missing: list[str]
    partial: list[tuple[Path, str]]
    failed: list[tuple[Path, str]]
    foreign: list[tuple[Path, str]]
    damaged: list[tuple[Path, str]]
    unverified: list[Path]

    @property
    def incomplete(self) -> bool:
        """Whether results read from the store leave runs of its sweep out, or found files
        that are not its runs: a report built from it must say so."""
        return bool(self.missing or self.partial or self.foreign or self.damaged)


def _without_wall(obj: Any) -> Any:
    """`obj` without any `*_seconds` key at any depth: timings differ between identical runs."""
    if isinstance(obj, dict):
        return {k: _without_wall(v) for k, v in obj.items() if not k.endswith("_seconds")}
    if isinstance(obj, list):
        return [_without_wall(v) for v in obj]
    return obj
