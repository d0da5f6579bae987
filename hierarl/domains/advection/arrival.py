"""`Arrival`: the wave that reaches the actuator on a step, read from the stored history of the
probe nearest upstream of it -- what the thesis's displacement-conservation reward and its
belief critic compare the actuator with.

The observation holds no value at the actuator, but the CFL-1 scheme transports the wave
exactly one cell per step and there is no source between that probe (cell p) and the
actuator (cell c): the wave the control meets on the step from state s_m to s_m+1 is
u[c - 1] at step m, which is the probe's value `lag` = c - 1 - p steps earlier, in the
observation s_m-lag. So a reward that keeps the probe's history of its episode knows the
arriving wave exactly, `lag` steps after the episode starts (before that it came from the
warm-up, which the episode did not observe: `None`).

A reward that keeps a history must know where an episode starts. It is told nothing, so the
`ProbeHistory` recognises it: a transition whose `state` is not the `next_state` of the last
one starts a new trajectory (a reset, a new trial, or a start placed by hand).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from hierarl.errors import SpecError

__all__ = ["Arrival", "arrival", "ProbeHistory"]


@dataclass(frozen=True)
class Arrival:
    """Where the arriving wave is seen: state index `probe` of the probe nearest upstream of
    the actuator, `lag` steps before it arrives; state index `control` of the level just
    applied; the advection `speed` (a control C makes a jump C / speed) and the actuator's
    saturation `max_control`."""

    probe: int
    lag: int
    control: int
    speed: float
    max_control: float


def arrival(world) -> Arrival:
    """The `Arrival` of `world` (an `Advection`), from its snapped grid positions."""
    try:
        pos, space, dx = world.positions, world.space, float(world.dx)
    except AttributeError:
        raise SpecError(f"arrival needs an Advection world, got {world!r}") from None
    probes = np.asarray(pos["probes"], dtype=float)
    nearest = int(np.argmax(probes))
    lag = int(round((pos["actuator"] - probes[nearest]) / dx)) - 1
    return Arrival(space.index(f"probe_{nearest}"), lag, space.index("control"),
                   float(world.speed), float(world.max_control))


@dataclass
class ProbeHistory:
    """The last `lag` + 1 probe values of the current trajectory, for one reward (each reward
    keeps its own)."""

    where: Arrival
    values: deque = field(default_factory=deque)
    last: tuple | None = None

    def arriving(self, state: tuple, next_state: tuple) -> float | None:
        """The wave arriving at the actuator on the transition `state` -> `next_state`
        (None in the first `lag` steps of a trajectory); records the transition."""
        if self.last is None or tuple(state) != self.last:  # a new trajectory starts here
            self.values = deque([float(state[self.where.probe])], maxlen=self.where.lag + 1)
        wave = self.values[0] if len(self.values) == self.where.lag + 1 else None
        self.values.append(float(next_state[self.where.probe]))
        self.last = tuple(next_state)
        return wave
