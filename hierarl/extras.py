"""The optional extras, in one lazy registry (after Unified Planning's engine factory).

Each extra of `pyproject.toml` that code depends on is declared once here: the modules it
provides and what it is for. `missing(name)` says, without importing anything (importing
torch takes seconds, and a comparison asks before it starts), whether the extra can be used
here, and `require(name, what)` is the one error that says how to install it. An agent whose
extra is missing stays an agent factory that says so (`supports`, `BaselineSpec.missing`), so
a comparison can leave it out instead of failing.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

from hierarl.errors import SpecError

__all__ = ["Extra", "EXTRAS", "missing", "require"]


@dataclass(frozen=True)
class Extra:
    """One extra: its `pyproject.toml` name, the modules it provides, what it is for."""

    name: str
    modules: tuple[str, ...]
    purpose: str

    @property
    def install(self) -> str:
        """The command that installs it."""
        return f"pip install 'hierarl[{self.name}]'"


EXTRAS: dict[str, Extra] = {extra.name: extra for extra in (
    Extra("baselines", ("stable_baselines3", "torch"), "the Stable-Baselines3 agents"),
    Extra("dask", ("dask", "distributed"), "sweeps on a Dask cluster"),
    Extra("ray", ("ray",), "sweeps on a Ray cluster"),
    Extra("peer", ("pyperplan",), "the planner's cross-check against pyperplan"),
    Extra("browser", ("playwright",), "the report's browser test"),
)}


def missing(name: str) -> str | None:
    """None where the extra `name` is installed, else the command that installs it."""
    extra = EXTRAS[name]
    if all(importlib.util.find_spec(module) is not None for module in extra.modules):
        return None
    return extra.install


def require(name: str, what: str) -> None:
    """`SpecError` saying that `what` needs the extra `name`, and how to install it, where it
    is missing."""
    install = missing(name)
    if install is not None:
        raise SpecError(f"{what} needs {EXTRAS[name].purpose} (the {name} extra), which is "
                        f"not installed: {install}")
