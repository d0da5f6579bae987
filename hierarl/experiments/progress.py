"""A cell's state saved while it runs, so a killed cell resumes where it was, not from zero.

Most cells take seconds and simply rerun after a kill. Some take hours: PPO at a million
interactions is ~13 CPU-minutes a run, and a flow-control experiment has dozens. A cell that
declares `resumable = True` is given a `Progress` by the engine (`Cell.execute(...,
progress=...)`); at a trial boundary it calls `save` with its whole state (the `TrialRun`,
whose agent and generators are pickled with it, and anything of its own such as the best
model so far), which writes only when `seconds` have passed since the last save; on its next
start `load` gives that state back and the cell goes on. Because the state holds every
generator, a resumed cell's records are the uninterrupted cell's.

Why the files are signed. The state of a deep-RL agent holds torch tensors and an SB3 model,
which only an unpickler that trusts torch and SB3 can rebuild, and trusting their
reconstructors means a planted file could run code. Opening a run directory someone else made
must never run its code (`rundir`), so each file carries an HMAC-SHA256 of its header and
pickle under a key only this user can read (`progress.key` in `$HIERARL_STATE_DIR`, default
`~/.local/state/hierarl`, mode 0600, made on first use). A file whose tag does not verify
(someone else's, damaged), or whose header names another run or another hierarl version, is
ignored: the cell starts from zero and its next save replaces the file. (This is how Jupyter
decides which notebooks' outputs it trusts.) Without a usable key directory nothing is saved
and cells restart, as before.

Where they live: `<store>/progress/<run_id>.pkl`, removed by the engine once the cell is
committed complete; a failed cell's file stays, so that `--resume` (which runs failed cells
again) continues it rather than losing its trials to the failure. Only local backends (sequential, loky) are given one; a Dask or Ray worker may not
see the store's directory, so there a killed cell restarts.
"""

from __future__ import annotations

import hashlib
import hmac
import io
import json
import os
import secrets
import time
from pathlib import Path
from typing import Any, Callable, Collection

from hierarl.errors import SpecError
from hierarl.experiments.rundir import pickled, unpickle, write_atomic

__all__ = ["Progress", "progress_path", "check_seconds", "saved_progress"]

_SCHEMA = 1
_KEY_FILE = "progress.key"


def progress_path(store: "str | Path", run_id: str) -> Path:
    """Where the engine keeps the progress of run `run_id` of the store `store`."""
    return Path(store) / "progress" / f"{run_id}.pkl"


def saved_progress(store: "str | Path") -> dict[str, int]:
    """`{run id: trials saved}` of the progress files in `store`, read from their headers only
    (nothing is unpickled or verified: what `hierarl status` shows of the runs in progress)."""
    found = {}
    for path in sorted((Path(store) / "progress").glob("*.pkl")):
        try:
            with open(path, "rb") as f:
                header = json.loads(f.readline())
            found[path.stem] = int(header["trials"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # damaged or not ours: the engine ignores it too
    return found


def check_seconds(seconds: Any) -> float:
    """`seconds` between saves as a float, or a SpecError saying what is valid."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not seconds >= 0:
        raise SpecError(f"checkpoint seconds must be a number >= 0 (0: save at every trial), "
                        f"got {seconds!r}")
    return float(seconds)


def _key_directory() -> Path:
    return Path(os.environ.get("HIERARL_STATE_DIR")
                or Path.home() / ".local" / "state" / "hierarl")


def _key() -> bytes | None:
    """This user's signing key, made on first use; None where it cannot be kept."""
    directory = _key_directory()
    path = directory / _KEY_FILE
    try:
        return path.read_bytes()
    except FileNotFoundError:
        pass
    except OSError:
        return None
    try:
        directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    except FileExistsError:  # another worker made it in between
        return path.read_bytes()
    except OSError:
        return None
    with os.fdopen(fd, "wb") as f:
        f.write(secrets.token_bytes(32))
    return path.read_bytes()


def _tag(key: bytes, header: bytes, payload: bytes) -> bytes:
    return hmac.new(key, header + b"\n" + payload, hashlib.sha256).hexdigest().encode()


class Progress:
    """The progress file of one cell (see the module docstring).

    Parameters
    ----------
    path : the file (`progress_path`).
    run_id : the cell's run id, written in the header and checked on load.
    seconds : float >= 0
        At most one save per this many seconds of the cell's wall time, counted from its first
        `save` call (0: at every call).
    clock : where the time comes from (`time.monotonic`; a test passes its own).

    The engine makes one per cell before the cells are handed out; the file is touched only
    by the worker that runs the cell, and removed by the engine once the cell is committed
    complete (a failed cell's stays, for `--resume` to continue from).
    """

    def __init__(self, path: "str | Path", run_id: str, *, seconds: float = 60.0,
                 clock: Callable[[], float] = time.monotonic):
        self.path, self.run_id, self.seconds = Path(path), run_id, check_seconds(seconds)
        self.clock = clock
        self._key = _key()
        self._last: float | None = None  # the clock at the last save (or the first call)

    def _identity(self) -> dict:
        """What a file must name to be this cell's, written by this version of hierarl."""
        from hierarl import __version__

        return {"schema": _SCHEMA, "run_id": self.run_id, "hierarl": __version__}

    def save(self, state: Any, trials: int) -> bool:
        """Write `state` (after `trials` trials) if `seconds` have passed since the last save;
        whether it wrote."""
        now = self.clock()
        if self._last is None:
            self._last = now
        if self._key is None or now - self._last < self.seconds:
            return False
        header = json.dumps({**self._identity(), "trials": trials}, sort_keys=True).encode()
        payload = pickled(state)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(self.path, header + b"\n" + _tag(self._key, header, payload) + b"\n"
                     + payload)
        self._last = self.clock()
        return True

    def load(self, expected: type, allow: Collection[str] = ()) -> Any | None:
        """The saved state (an `expected`), or None: no file, or one this user's key did not
        sign for this run and this hierarl version (ignored, never unpickled). `allow`: the
        modules its classes come from beyond hierarl's own (`rundir.load_pickle`; torch, SB3
        and gymnasium for a deep-RL agent), trusted only in a file this user signed."""
        if self._key is None:
            return None
        try:
            data = self.path.read_bytes()
        except OSError:
            return None
        header, _, rest = data.partition(b"\n")
        tag, _, payload = rest.partition(b"\n")
        if not hmac.compare_digest(tag, _tag(self._key, header, payload)):
            return None
        saved = json.loads(header)
        if {k: saved.get(k) for k in self._identity()} != self._identity():
            return None  # another run's state, or another version's classes
        return unpickle(io.BytesIO(payload), self.path, "cell progress", expected, allow)
