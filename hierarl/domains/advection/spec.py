"""The advection channel's entry in spec files."""

from __future__ import annotations

from typing import Literal

from hierarl.domains.spec import WorldSpecModel

__all__ = ["AdvectionSpec"]


class AdvectionSpec(WorldSpecModel):
    """`Advection`'s forcing, grid and actuator arguments (the flow-control world; its
    geometry is the thesis's); its quality is the fraction of the oracle's cost reduction, not
    step efficiency. Default 100 cells (dt 0.5 s, 100-step episodes), the world of
    experiments/flow_control.toml."""

    kind: Literal["advection"] = "advection"
    n_cells: int = 100
    frequency: tuple[float, float] = (0.05, 0.15)
    amplitude: tuple[float, float] = (0.5, 1.0)
    harmonics: int = 1
    levels: int = 11
    max_control: float | None = None
    episode_steps: int | None = None
    warmup: int | None = None
