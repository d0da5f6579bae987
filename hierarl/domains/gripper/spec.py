"""The gripper worlds' entries in spec files: `gripper`, `fetch`, `obstructed`."""

from __future__ import annotations

from typing import Literal

from hierarl.domains.registry import world_class
from hierarl.domains.spec import WorldSpecModel
from hierarl.worlds.base import World

__all__ = ["GripperSpec", "FetchSpec", "ObstructedSpec"]


class GripperSpec(WorldSpecModel):
    """`GripperBlock`'s constructor arguments; defaults are the paper's world."""

    kind: Literal["gripper"] = "gripper"
    block_width: int = 4
    solid: bool = False
    start_distance: tuple[int, int] = (1, 25)
    start_aperture: tuple[int, int] | None = None
    start_arm: tuple[int, int] = (0, 20)


class FetchSpec(GripperSpec):
    """`FetchGripper`: the gripper world where a gripped block is carried along the line."""

    kind: Literal["fetch"] = "fetch"


class ObstructedSpec(GripperSpec):
    """`ObstructedGripper`: the gripper world with a barrier on the track at `at`, of
    `height`, present from step `appears` of each trial (None: never) to `disappears`."""

    kind: Literal["obstructed"] = "obstructed"
    at: int = 12
    height: int = 5
    appears: int | None = 0
    disappears: int | None = None

    def build(self) -> World:
        # appears/disappears = None are meaningful (never), so they are passed as given
        given = self.model_dump(exclude={"kind", "start_aperture"})
        if self.start_aperture is not None:
            given["start_aperture"] = self.start_aperture
        return world_class(self.kind)(**given)
