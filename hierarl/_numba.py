"""The optional numba dependency (`pip install 'hierarl[fast]'`), imported in one place.

hierarl runs without numba: the compiled decision loop (`hierarl.activities.compiled`) is an
accelerator whose records are identical to the Python loop's, so a missing or broken numba only
costs speed. Modules that compile code import numba directly and are imported only after
`numba_missing()` returned None.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

__all__ = ["numba_missing", "type_once", "kernel"]


@lru_cache(maxsize=None)
def numba_missing() -> str | None:
    """None where numba imports, else why not (for the messages that refuse the compiled loop)."""
    try:
        import numba  # noqa: F401
    except Exception as exc:  # noqa: BLE001 -- a broken install is as missing as an absent one
        return (f"numba is not available ({type(exc).__name__}: {exc}); install it with "
                f"pip install 'hierarl[fast]'")
    return None


# The modules whose compiled functions call (and so inline) one another: a cached function of
# one is stale when any of them changes, which numba's cache cannot see (`kernel`).
_KERNEL_SOURCES = ("_numba.py", "_bitgen.py", "worlds/kernel.py", "approximators/tree_arrays.py",
                   "approximators/_kernels.py", "approximators/_exact_kernels.py",
                   "activities/_loop_kernel.py")


@lru_cache(maxsize=None)
def _sources_hash() -> str:
    """A hash of every module in `_KERNEL_SOURCES`."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _KERNEL_SOURCES:
        digest.update((root / name).read_bytes())
    return digest.hexdigest()


def kernel(function=None, *, counted: bool = False):
    """`numba.njit` for the compiled loop's functions: cached on disk, keyed to the source of
    every module in `_KERNEL_SOURCES`, without the GIL, and (unless `counted`) without
    reference counting (numba's `_nrt=False`).

    The cache key: numba keys a cached function to its own bytecode only, so a function that
    inlines a helper of another module would run stale code after that module changed (until
    its `__pycache__` was cleared); adding the sources' hash to the key recompiles it instead.

    No reference counting: these functions allocate nothing and only read and write arrays
    their caller owns for the whole call, so the counts are not needed -- and counting was most
    of their time: numba increments and decrements the count of every array passed to every
    helper call, two atomic operations each, which made routing six single-leaf trees 40
    times slower (410 against 9 ns). A function that allocates needs `counted=True` (numba
    refuses to compile it otherwise)."""
    if function is None:
        return lambda f: kernel(f, counted=counted)
    import numba

    options = {} if counted else {"_nrt": False}
    dispatcher = numba.njit(cache=True, nogil=True, **options)(function)
    try:
        dispatcher._cache = _stamped_cache()(dispatcher.py_func)
    except Exception:  # noqa: BLE001 -- numba's internals moved: its own cache key, then
        pass
    return dispatcher


@lru_cache(maxsize=None)
def _stamped_cache() -> type:
    """numba's `FunctionCache` with `_sources_hash()` in every index key."""
    from numba.core.caching import FunctionCache

    class StampedCache(FunctionCache):
        def _index_key(self, sig, codegen):
            return super()._index_key(sig, codegen) + (_sources_hash(),)

    return StampedCache


_TYPED: dict[type, list] = {}


def type_once(instance: tuple) -> None:
    """Let numba type every argument of `instance`'s namedtuple class as it types `instance`.

    numba types a namedtuple argument in Python, element by element, at every call of a
    compiled function: half a millisecond for the compiled loop's tables, more than many of
    its calls take. Every instance of those classes is built alike (the same dtypes, ranks,
    C order, writeable), so its type is computed once, from `instance`, and a later instance
    whose type would differ is a `TypeError` here rather than a wrong compiled call."""
    import numba
    from numba import types
    from numba.extending import typeof_impl

    cls = type(instance)
    fresh = types.NamedTuple([numba.typeof(v) for v in instance], cls)
    memo = _TYPED.get(cls)
    if memo is None:
        memo = _TYPED[cls] = [fresh]
        typeof_impl.register(cls)(lambda val, c: memo[0])
    elif memo[0] != fresh:
        raise TypeError(f"{cls.__name__}: {fresh} is not the type compiled for ({memo[0]})")
