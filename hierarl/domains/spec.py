"""`WorldSpecModel`: the base of a world's entry in a spec file.

Each domain declares the model of its world entries (`kind` plus the world's constructor
arguments) beside the world, and a spec file's `world = {kind = ..., ...}` is validated by the
model its `kind` names (`hierarl.domains.world_specs`). A model validates by building the
world once, so that a world's own `WorldError` (a `ValueError`) is reported at the entry's path
beside every other problem of the file.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, model_validator

from hierarl.worlds.base import World

__all__ = ["SpecModel", "WorldSpecModel"]


class SpecModel(BaseModel):
    """Base of every spec model: immutable (a config must not change after its run id is
    taken) and strict about keys (a misspelt key would otherwise be silently ignored)."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class WorldSpecModel(SpecModel):
    """A world entry: `kind` names the model, `build()` makes the world."""

    kind: str

    @model_validator(mode="after")
    def _constructible(self) -> "WorldSpecModel":
        self.build()
        return self

    def build(self) -> World:
        """The world this entry describes (default: the registered class of `kind`, called
        with the entry's other fields, None ones left out)."""
        from hierarl.domains.registry import world_class

        return world_class(self.kind)(**self.model_dump(exclude={"kind"}, exclude_none=True))
