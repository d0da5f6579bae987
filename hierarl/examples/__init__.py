"""Named example hierarchies, usable from Python and from the CLI (`--agent NAME`)."""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Callable

from hierarl.activities import Activity
from hierarl.errors import SpecError
from hierarl.examples.gripper import obtain

__all__ = ["obtain", "AGENTS", "load_agent"]

AgentBuilder = Callable[..., Activity]

AGENTS: dict[str, AgentBuilder] = {"obtain": obtain}
"""Agent builders by CLI name: each is `builder(world, spec=None) -> Activity`."""


def load_agent(name: str) -> AgentBuilder:
    """A builder by name: a key of `AGENTS`, `package.module:function`, or `file.py:function`.

    The last two let a user run their own hierarchy from the command line:
    `hierarl trials gripper --agent my_hierarchies.py:fetch`.
    """
    if name in AGENTS:
        return AGENTS[name]
    if ":" not in name:
        raise SpecError(f"unknown agent {name!r}; valid agents are {sorted(AGENTS)}, "
                        f"'package.module:function' or 'file.py:function'")
    where, attr = name.rsplit(":", 1)
    try:
        if where.endswith(".py"):
            spec = importlib.util.spec_from_file_location(Path(where).stem, where)
            if spec is None or not Path(where).is_file():
                raise FileNotFoundError(where)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        else:
            module = importlib.import_module(where)
    except (ImportError, FileNotFoundError) as exc:
        raise SpecError(f"agent {name!r}: cannot load {where!r} ({exc})") from None
    builder = getattr(module, attr, None)
    if not callable(builder):
        raise SpecError(f"agent {name!r}: {where!r} has no function {attr!r}")
    return builder
