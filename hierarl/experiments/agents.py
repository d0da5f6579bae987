"""Every kind of agent found by one name: `hierarl trials --agent KIND[:ARG]` and spec files.

A name is a hierarchy (a builder a registered domain declares, or a user's own,
`package.module:function` or `file.py:function`, called with the world), or one of the other
kinds a spec names by its `kind`: `planner:MODE`, `flat`, `sarsa`, `sb3:ALGORITHM`,
`sb3-flow:ALGORITHM`, `lattice-planner`, `cancelling-controller`, `plan-learned:TABLE`,
`dqn-joints:REWARD`. Only the `sb3` kinds need an extra (`baselines`).
`agent_spec` turns a name into the spec's agent entry, so the command line and a TOML file
build the same factory.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
from pathlib import Path
from typing import Any, Callable

from hierarl.activities import Activity
from hierarl.errors import SpecError
from hierarl.domains import hierarchy_builders
from hierarl.planner import MODES
from hierarl.worlds.base import World

__all__ = ["hierarchy_builder", "agent_names", "agent_entry", "KINDS"]

KINDS: dict[str, str | None] = {"planner": "mode", "flat": None, "sarsa": None,
                                "sb3": "algorithm", "sb3-flow": "algorithm",
                                "lattice-planner": None, "cancelling-controller": None,
                                "plan-learned": "table", "dqn-joints": "reward"}
"""The non-hierarchy agent kinds a name may start with, and the field its `:ARG` sets."""


def agent_names() -> list[str]:
    """The built-in agent names, for help texts and error messages."""
    return (sorted(hierarchy_builders()) + [f"planner:{m}" for m in MODES]
            + ["flat", "sarsa", "sb3:DQN", "sb3:PPO", "sb3-flow:PPO", "lattice-planner",
               "cancelling-controller", "dqn-joints:shaped", "dqn-joints:sparse"]
            + [f"plan-learned:{m}" for m in MODES])


def agent_entry(name: str, **hierarchy: Any) -> dict[str, Any]:
    """The spec entry (`{"kind": ..., ...}`) of the agent `name`; `hierarchy` holds the
    hierarchy's `preset` and `executor` where `name` is a hierarchy."""
    kind, _, arg = name.partition(":")
    if kind in KINDS:
        field = KINDS[kind]
        if arg and field is None:
            raise SpecError(f"agent {name!r}: {kind!r} takes no ':{arg}'")
        return {"kind": kind, **({field: arg} if arg else {})}
    return {"kind": "hierarchy", "name": name, **hierarchy}


def hierarchy_builder(name: str) -> Callable[[World], Activity]:
    """The hierarchy builder `name`: one of `AGENTS`, or `package.module:function` /
    `file.py:function` (loaded now, so that a missing file or function is refused before any
    run); `SpecError` names the agent and the valid ones."""
    _load(name)
    return _BuilderByName(name)


class _BuilderByName:
    """A builder kept by its name and looked up where it is called: a run (its checkpoint, a
    loky worker, a comparison's stored policy) pickles the builder its hierarchy is rebuilt
    with after a change of task, and a name pickles where a function does not (one from a
    file is not importable; and a run directory's loader admits no functions). Unpickling
    one runs nothing; only a change of task during a run calls it."""

    def __init__(self, name: str):
        self.__name__ = name

    def __call__(self, world: World) -> Activity:
        root = _load(self.__name__)(world)
        if not isinstance(root, Activity):
            raise SpecError(f"agent {self.__name__!r} returned {type(root).__name__} "
                            f"{root!r}, not the root Activity of a hierarchy")
        return root

    def __repr__(self) -> str:
        return f"hierarchy_builder({self.__name__!r})"


def _load(name: str) -> Callable[[World], Activity]:
    builders = hierarchy_builders()
    if name in builders:
        return builders[name]
    if ":" not in name:
        raise SpecError(f"unknown agent {name!r}; valid agents are {agent_names()}, "
                        f"'package.module:function' or 'file.py:function'")
    where, attr = name.rsplit(":", 1)
    try:
        if where.endswith(".py"):
            if not Path(where).is_file():
                raise FileNotFoundError(f"no such file {where!r}")
            spec = importlib.util.spec_from_file_location(Path(where).stem, where)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except (ImportError, FileNotFoundError) as exc:
        raise SpecError(f"agent {name!r}: cannot load {where!r} ({exc})") from None
    except Exception as exc:  # noqa: BLE001 -- the user's module failed as it ran: say how
        raise SpecError(f"agent {name!r}: loading {where!r} raised {type(exc).__name__}: "
                        f"{exc}") from None
    builder = getattr(module, attr, None)
    if not callable(builder):
        raise SpecError(f"agent {name!r}: {where!r} has no function {attr!r}")
    try:
        inspect.signature(builder).bind(None)
    except TypeError:
        raise SpecError(f"agent {name!r}: {attr}{inspect.signature(builder)} must take one "
                        f"argument, the world, and return the root Activity") from None
    except ValueError:  # no signature to inspect (a builtin): it is called as it is
        pass
    return builder
