"""The optional numba dependency (`pip install 'hierarl[fast]'`), imported in one place.

hierarl runs without numba: the compiled decision loop (`hierarl.activities.compiled`) is an
accelerator whose records are identical to the Python loop's, so a missing or broken numba only
costs speed. Modules that compile code import numba directly and are imported only after
`numba_missing()` returned None.
"""

from __future__ import annotations

from functools import lru_cache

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


def kernel(function):
    """`numba.njit` for the compiled loop's functions: cached on disk, without the GIL, and
    without reference counting (numba's `_nrt=False`).

    These functions allocate nothing and only read and write arrays their caller owns for the
    whole call, so the counts are not needed -- and counting was most of their time: numba
    increments and decrements the count of every array passed to every helper call, two
    atomic operations each, which made routing six single-leaf trees 40 times slower (410
    against 9 ns). A function that allocates cannot use this (numba refuses to compile it)."""
    import numba

    return numba.njit(cache=True, nogil=True, _nrt=False)(function)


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
