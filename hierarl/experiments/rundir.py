"""The files of a run directory: opening one never runs its code, writing one never goes
through a planted link, and one process writes a directory at a time.

Run directories are shared (a colleague's `--out`, a downloaded comparison), so everything
hierarl reads from one is treated as written by a stranger:

- **Pickles** (a `hierarl trials` checkpoint, a comparison's `policies/*.pkl`) are read by
  `load_pickle`, an unpickler that resolves only hierarl's own classes (from the packages that
  hold agents, worlds and their parts, never the command line or the experiment drivers), a
  few reviewed hierarl reconstructors and constants, numpy's array, dtype and random-generator
  reconstruction, the pieces of networkx and pymunk that worlds and hierarchies hold, and
  harmless builtins and `collections` types. A plain `pickle.load` resolves any global, so a
  planted `__reduce__` could call `os.system`; here it is a `SpecError` naming the file and
  the refused global, raised before anything is called. Bound methods (`getattr`) are allowed
  only on hierarl objects and only for the method names hierarl caches (`_METHODS`).
- **Paths named inside a store file** (`comparison.json`'s stores and policies) are resolved
  by `inside`, which refuses an absolute path or one that leaves the directory (`..`, a link).

Everything hierarl writes into a run directory goes through `atomic_file` (whole files:
checkpoints, manifests, policies, summaries) or `create_new` (a run file written line by line):
the temporary `<name>.part` is created with `O_CREAT | O_EXCL | O_NOFOLLOW`, so a link planted
under that name is removed rather than followed, and a whole file appears by `os.replace`
only once it is flushed and fsynced, so a reader sees the old file or the new one.

`writer_lock` gives a directory one writer: an `fcntl.flock` on `.hierarl.lock`, which records
the holder's pid and start time so a refused second writer can say who holds it. The kernel
drops a flock when its process dies, so a lock left by a killed writer is simply taken over.
"""

from __future__ import annotations

import contextlib
import datetime
import fcntl
import gzip
import inspect
import json
import os
import pickle
from pathlib import Path
from typing import IO, Any, Collection, Iterator

from hierarl.errors import HierarlError, SpecError

__all__ = ["load_pickle", "unpickle", "dump_pickle", "pickled", "atomic_file", "write_atomic",
           "create_new", "commit", "inside", "writer_lock", "LOCK_FILE"]

LOCK_FILE = ".hierarl.lock"

# hierarl's packages whose classes a checkpoint or policy holds: agents, worlds, their parts.
# Left out on purpose: the command line and the experiment drivers (a `RunWriter` writes
# files when constructed, a spec's `load` imports agent files), whose objects no run holds.
_HIERARL = ("hierarl.agent", "hierarl.activities", "hierarl.approximators", "hierarl.worlds",
            "hierarl.planner", "hierarl.shaping", "hierarl.domains", "hierarl.state",
            "hierarl.errors", "hierarl.experiments.trials", "hierarl.experiments.agents")

# hierarl's non-class globals a pickle may name: `__reduce__` reconstructors, the goal bounds,
# the named rewards a QSpec holds. Each is reviewed: none touches files, imports or processes.
_HIERARL_VALUES = frozenset({
    ("hierarl.activities.activity", "Maximize"), ("hierarl.activities.activity", "Minimize"),
    ("hierarl.state", "Maximize"), ("hierarl.state", "Minimize"),
    ("hierarl.activities.learner", "_distance_reduction"),
    ("hierarl.activities.learner", "_step_cost"),
    ("hierarl.worlds.base", "_element"), ("hierarl.approximators.tile", "_tile_grid"),
    ("hierarl.errors", "_planning_error"),
})

# the methods hierarl objects cache as bound methods (a learner's exploration `select`, a Q
# function's `predict_one`, a root's `achieved`): what a pickle's `getattr(obj, name)` may get
_METHODS = frozenset({"select", "predict_one", "achieved"})

# libraries whose classes (never functions) worlds and hierarchies hold: a hierarchy's
# networkx graph, the pymunk space of the navigation and arm-push worlds
_LIBRARY_CLASSES = frozenset({
    "networkx.classes.graph", "networkx.classes.digraph", "networkx.classes.multigraph",
    "networkx.classes.multidigraph", "networkx.classes.coreviews",
    "networkx.classes.reportviews",
    "pymunk.body", "pymunk.constraints", "pymunk.shapes", "pymunk.shape_filter", "pymunk.space",
    "pymunk.vec2d", "pymunk.bb", "pymunk.transform",
    "sklearn.tree._classes", "sklearn.tree._tree",  # a plan-learned agent's induced tree
})


def _numpy(*names: str) -> set[tuple[str, str]]:
    """numpy's array reconstruction under both its module names (numpy 2 `_core`, numpy 1
    `core`), so a file from either reads."""
    return {(f"numpy.{core}.{module}", name) for core in ("_core", "core")
            for module, name in (n.split(":") for n in names)}


# exact globals from outside hierarl: data types and numpy's reconstruction of arrays, dtypes,
# scalars and random generators (a checkpoint resumes its generators exactly)
_GLOBALS = frozenset({
    ("builtins", "slice"), ("builtins", "set"), ("builtins", "frozenset"),
    ("builtins", "complex"), ("builtins", "bytearray"), ("builtins", "range"),
    ("collections", "OrderedDict"), ("collections", "Counter"), ("collections", "deque"),
    ("collections", "defaultdict"),
    ("numpy", "dtype"), ("numpy", "ndarray"),
    *_numpy("multiarray:_reconstruct", "multiarray:scalar", "numeric:_frombuffer"),
    ("numpy.random._pickle", "__generator_ctor"), ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._generator", "Generator"), ("numpy.random._pcg64", "PCG64"),
    ("numpy.random._pcg64", "PCG64DXSM"), ("numpy.random._mt19937", "MT19937"),
    ("numpy.random._philox", "Philox"), ("numpy.random._sfc64", "SFC64"),
    ("numpy.random.bit_generator", "SeedSequence"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
})


def _registered_packages() -> frozenset[str]:
    """The top-level packages of the registered third-party domains' worlds: code the user
    installed or registered, and imports anyway, so a run directory may name its classes (and
    only its classes, as for hierarl's own)."""
    from hierarl.domains import domains

    return frozenset(cls.__module__.split(".")[0] for domain in domains().values()
                     for cls in domain.worlds.values()) - {"hierarl"}


def _within(module: str, packages: Collection[str]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


class _RunDirUnpickler(pickle.Unpickler):
    """`pickle.Unpickler` that resolves only the globals the module docstring lists (plus any
    global of the modules the caller names in `allow`), checking each before importing
    anything."""

    def __init__(self, file: IO[bytes], path: Path, allow: Collection[str]) -> None:
        super().__init__(file)
        self._path, self._allow = path, tuple(allow)

    def _refuse(self, what: str) -> SpecError:
        return SpecError(f"{self._path} refuses to load {what}: a run directory's files may "
                         f"only hold hierarl's own objects (and numpy arrays), so opening one "
                         f"never runs its code")

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _GLOBALS:
            return super().find_class(module, name)
        if (module, name) == ("builtins", "getattr"):
            return self._method
        if (module, name) in _HIERARL_VALUES or _within(module, self._allow):
            return super().find_class(module, name)  # reviewed, or vouched for by the caller
        classes_only = (_HIERARL if _within(module, ("hierarl",))
                        else _LIBRARY_CLASSES | _registered_packages())
        if not _within(module, classes_only):
            raise self._refuse(f"{module}.{name}")
        try:
            obj = super().find_class(module, name)
        except (ImportError, AttributeError):
            raise self._refuse(f"{module}.{name} (no such class)") from None
        # a class defined in that module: not a function, not a module or class re-exported
        # there (`hierarl.x.os`), not an attribute reached through a dotted name
        if isinstance(obj, type) and obj.__module__ == module:
            return obj
        raise self._refuse(f"{module}.{name}")

    def _method(self, obj: Any, name: str) -> Any:
        """`getattr` as a pickle may use it: the bound methods hierarl objects cache, nothing
        else (a class's or module's attribute could be any function)."""
        owner = type(obj)
        what = f"getattr({owner.__module__}.{owner.__qualname__}, {name!r})"
        ours = _within(owner.__module__, _HIERARL) and name in _METHODS
        vouched = _within(owner.__module__, self._allow) and not name.startswith("_")
        if isinstance(obj, type) or not (ours or vouched):
            raise self._refuse(what)
        method = getattr(obj, name)
        if not inspect.ismethod(method) or method.__self__ is not obj:
            raise self._refuse(what)
        return method


def load_pickle(path: "str | Path", what: str, expected: type,
                allow: Collection[str] = ()) -> Any:
    """The `expected` object pickled in `path` (a `what`, e.g. "trial-run checkpoint"), read
    without running anything the file names beyond the allowed globals.

    `allow` names further modules (or packages) the caller trusts with its process, for runs
    of a world or agent defined outside hierarl (a test's world; `["torch",
    "stable_baselines3", "gymnasium", "hierarl.baselines"]` for a deep-RL baseline's run):
    any of their globals, and their objects' public methods, may be rebuilt, so name only
    modules whose files you would run. Every problem (a refused global, a damaged or empty
    file, another object) is a one-line `SpecError`.
    """
    path = Path(path)
    try:
        with open(path, "rb") as raw:
            return unpickle(raw, path, what, expected, allow)
    except OSError as e:
        raise SpecError(f"cannot read {path}: {e.strerror or e}") from None


def unpickle(raw: IO[bytes], path: "str | Path", what: str, expected: type,
             allow: Collection[str] = ()) -> Any:
    """`load_pickle` of an open binary stream (gzip-packed by `dump_pickle`, or a plain
    pickle) that came from `path`, for a file whose pickle follows a header of its own (a
    cell's progress file, `hierarl.experiments.progress`)."""
    path = Path(path)
    try:
        start = raw.tell()
        packed = raw.read(2) == _GZIP_MAGIC  # `dump_pickle`'s; a plain pickle loads too
        raw.seek(start)
        with (gzip.GzipFile(fileobj=raw, mode="rb") if packed
              else contextlib.nullcontext(raw)) as f:
            obj = _RunDirUnpickler(f, path, allow).load()
    except HierarlError:
        raise
    except Exception as e:  # noqa: BLE001 -- a damaged file fails in any reconstructor
        raise SpecError(f"{path} is not a readable {what} ({type(e).__name__}: {e}); "
                        f"it is damaged or was not written by hierarl") from None
    if not isinstance(obj, expected):
        raise SpecError(f"{path} is not a hierarl {what}: it holds a {type(obj).__name__}")
    return obj


_GZIP_MAGIC = b"\x1f\x8b"


def dump_pickle(path: "str | Path", obj: Any) -> None:
    """Pickle `obj` to `path` atomically (see `atomic_file`), gzip-compressed at level 1.

    A run's learned state is mostly small numbers in float64 (a discrete world's features
    and targets, trial counters in int64) and its records repeat the same keys, so the
    fastest zlib level shrinks a checkpoint about ninefold (1.08 to 0.13 MB after 1,000
    trials of the paper's hierarchy) for about 15 ms (`benchmarks/bench_checkpoint.py`);
    `load_pickle` reads either form."""
    with atomic_file(path) as f:
        f.write(pickled(obj))


def pickled(obj: Any) -> bytes:
    """`obj` pickled and gzip-packed as `dump_pickle` writes it (and `unpickle` reads it)."""
    return gzip.compress(pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL),
                         compresslevel=1, mtime=0)


# ---------------------------------------------------------------------------------- writing

def _fsync_dir(directory: Path) -> None:
    """Make a rename in `directory` durable: without this a crash can undo it."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(src: Path, dst: Path) -> None:
    """Atomically rename `src` (already fsynced) to `dst` and make the rename durable. A link
    planted at `dst` is replaced, never followed."""
    os.replace(src, dst)
    _fsync_dir(dst.parent)


def create_new(path: "str | Path") -> IO[bytes]:
    """`path` opened for writing as a new file of this process: `O_CREAT | O_EXCL |
    O_NOFOLLOW`, so the write lands in this directory and nowhere a planted link points.

    Whatever already has the name (a dead attempt's temporary file, a planted link) is
    removed first -- the name, never what a link points to; under `writer_lock` no live
    writer owns it. If something takes the name again in between, the write is refused.
    """
    path = Path(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        fd = os.open(path, flags, 0o644)
    except FileExistsError:
        raise SpecError(f"cannot write {path}: another process recreated it while hierarl "
                        f"was writing; is a second writer using this directory?") from None
    except OSError as e:
        raise SpecError(f"cannot write {path}: {e.strerror or e}") from None
    return os.fdopen(fd, "wb")


@contextlib.contextmanager
def atomic_file(path: "str | Path") -> Iterator[IO[bytes]]:
    """A binary file to write `path` through: the data goes to `<name>.part` (`create_new`),
    is flushed and fsynced, and replaces `path` when the block ends without an exception; an
    exception removes the temporary file and leaves `path` as it was."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    f = create_new(tmp)
    try:
        yield f
        f.flush()
        os.fsync(f.fileno())
    except BaseException:
        f.close()
        tmp.unlink(missing_ok=True)
        raise
    f.close()
    commit(tmp, path)


def write_atomic(path: "str | Path", data: "str | bytes") -> Path:
    """Write `data` (text as UTF-8) to `path` so that a reader sees the old file or the new
    one, never half, and never through a planted link (see `atomic_file`)."""
    with atomic_file(path) as f:
        f.write(data.encode() if isinstance(data, str) else data)
    return Path(path)


def inside(root: "str | Path", relative: Any, source: "str | Path") -> Path:
    """`root / relative` for a path that the file `source` names, refused (`SpecError`) unless
    it is a relative path that stays inside `root` once resolved (no `..`, no absolute path,
    no link out), so a store's files cannot make hierarl read or write elsewhere."""
    root = Path(root)
    if not isinstance(relative, str) or not relative:
        raise SpecError(f"{source} names {relative!r} where a path inside {root} belongs")
    target = root / relative
    base = root.resolve()
    resolved = target.resolve()
    if Path(relative).is_absolute() or (resolved != base and base not in resolved.parents):
        raise SpecError(f"{source} names {relative!r}, which leads outside {root}; paths in a "
                        f"run directory's files must stay inside it")
    return target


# ---------------------------------------------------------------------------------- locking

_HELD: dict[Path, int] = {}  # lock file -> nesting depth in this process (flock is per open)


def _holder(fd: int) -> str:
    """Who holds the lock, as the lock file tells it."""
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        info = json.loads(os.read(fd, 4096) or b"{}")
        pid = int(info["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"
    alive = True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        alive = False
    except PermissionError:
        pass
    who = f"pid {pid} ({info.get('command', 'hierarl')}, started {info.get('started', '?')})"
    return who if alive else f"{who}, which has exited while a process it started holds on"


@contextlib.contextmanager
def writer_lock(directory: "str | Path", command: str) -> Iterator[Path]:
    """Hold `directory`'s writer lock for the block (creating the directory): a second
    writer is refused at once with a `SpecError` naming the holder's pid. `command` is what
    the lock file says holds it. Nested use in one process is fine; readers need no lock."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        lock = (directory / LOCK_FILE).resolve()
    except OSError as e:
        raise SpecError(f"cannot write to {directory}: {e.strerror or e}; give a directory "
                        f"that can be created and written") from None
    if lock in _HELD:
        _HELD[lock] += 1
        try:
            yield lock
        finally:
            _HELD[lock] -= 1
        return
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as e:
        raise SpecError(f"cannot lock {directory} for writing ({lock}: {e.strerror or e})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SpecError(f"{directory} is being written by {_holder(fd)}; a run directory "
                            f"has one writer at a time: wait for it to end, or choose another "
                            f"--out") from None
        started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"pid": os.getpid(), "started": started,
                                  "command": command}).encode(), 0)
        _HELD[lock] = 1
        try:
            yield lock
        finally:
            del _HELD[lock]
    finally:
        os.close(fd)  # releases the flock
