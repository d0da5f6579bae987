"""`VecAdvection`: N advection channels of one `Advection` configuration stepped together as
numpy arrays, so that a deep-RL learner's interaction rate is bound by its network, not by
N Python-level world steps.

The physics is `Advection`'s, line for line, on a (N, n_cells) field: the exact CFL-1 upwind
shift, the forcing point source F(t) = sum_k A_k sin(2 pi nu_k t + phi_k) (each channel its own
harmonics, drawn at reset in the order `Advection._sample_start` draws them), the actuator
point source saturated at +/- max_control, the probes, the control and the window's L2 cost.
Each operation is the scalar world's in the same order (the harmonics are summed one by one as
Python's `sum` does), so channel i follows the trajectory that an `Advection` reset from the
same generator follows under the same controls; `tests/test_advection_vector.py` holds the two
to 1e-12 (numpy's vectorised sine and the window's dot product may round in another last bit
than `math.sin` and BLAS's `ddot`).

A channel is loaded from a scalar world (`load`) and written back to it (`store`), so an
agent can run the trial run's own world as channel 0 and draw the others itself.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.domains.advection.world import Advection, Forcing

__all__ = ["VecAdvection"]


def _row_dots(a: np.ndarray) -> np.ndarray:
    """Each row's dot product with itself: numpy 2's `vecdot` gufunc (a quarter of einsum's
    call cost), einsum before numpy 2."""
    return np.vecdot(a, a) if hasattr(np, "vecdot") else np.einsum("ij,ij->i", a, a)


def _as_slice(cells: Sequence[int]) -> "slice | np.ndarray":
    """Evenly spaced increasing cells as a slice (a strided view costs a fifth of a gather),
    others as an index array."""
    step = cells[1] - cells[0] if len(cells) > 1 else 1
    if step > 0 and all(b - a == step for a, b in zip(cells, cells[1:])):
        return slice(cells[0], cells[-1] + 1, step)
    return np.asarray(cells)


class VecAdvection:
    """`n` channels of `world`'s configuration (its geometry, ranges, levels and warm-up; its
    current state is not copied: `reset` or `load` a channel first).

    Arrays: `u` (n, n_cells) the fields, `t` (n,) the steps since each channel's forcing
    started, `state` (n, variables) the last observations (`world.space`'s order),
    `episode_cost` (n,) the cost summed since each channel's reset (its warm-up excluded).

    The fields live in a ring buffer: the CFL-1 shift moves the view's start one column left
    instead of copying every cell (the buffer is copied back once per `_SLACK` steps), so a
    step costs the sources, the probes and the window, not the grid.
    """

    _SLACK = 1024
    _CHUNK = 128

    def __init__(self, world: Advection, n: int):
        if not isinstance(world, Advection):
            raise WorldError(f"VecAdvection needs an Advection world, got {world!r}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise WorldError(f"VecAdvection.n must be an integer >= 1 (channels), got {n!r}")
        self.world, self.n = world, int(n)
        k = world.harmonics
        self._buffer = np.zeros((self.n, self._SLACK + world.n_cells))
        self._start = self._SLACK
        self._t0 = np.zeros(self.n, dtype=np.int64)  # each channel's time at the table's start
        self._column = 0  # the forcing table's next column
        self._table: np.ndarray | None = None  # None: to be filled at the next step
        self.frequencies, self.amplitudes, self.phases = (np.zeros((self.n, k)) for _ in range(3))
        self.state = np.zeros((self.n, len(world.space.names)))
        self.episode_cost = np.zeros(self.n)
        self._probes = _as_slice(world._probe_cells)
        self._levels = np.asarray(world.levels)

    def __repr__(self) -> str:
        return f"VecAdvection({self.world!r}, n={self.n})"

    @property
    def u(self) -> np.ndarray:
        """The fields (n, n_cells), a view into the ring buffer."""
        return self._buffer[:, self._start:self._start + self.world.n_cells]

    @property
    def t(self) -> np.ndarray:
        """Each channel's steps since its forcing started (`Advection.n`)."""
        return self._t0 + self._column

    def reset(self, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Start every channel: channel i draws its forcing from `rngs[i]` (as
        `Advection.reset` does) and all are placed where the world's warm-up leaves them; the
        observations."""
        if len(rngs) != self.n:
            raise WorldError(f"VecAdvection.reset needs one generator per channel ({self.n}), "
                             f"got {len(rngs)}")
        w, k = self.world, self.world.harmonics
        # Advection draws uniform(*frequency, k), uniform(*amplitude, k), uniform(0, 2 pi, k):
        # 3k doubles in that order, each low + (high - low) * d, as one random(3k) does here
        d = np.stack([rng.random(3 * k) for rng in rngs])
        ranges = (w.frequency, w.amplitude, (0.0, 2.0 * math.pi))
        for j, (array, (low, high)) in enumerate(zip(
                (self.frequencies, self.amplitudes, self.phases), ranges)):
            array[:] = low + (high - low) * d[:, j * k:(j + 1) * k]
        # the warm-up in closed form: from rest with no control, after W steps cell f + j
        # holds the jump the forcing made at step W - 1 - j (0 + x = x: exactly as stepped)
        # (one sine computes the warm-up's jumps and the first forcing table after it)
        self._buffer[:] = 0.0
        self._start, warmup = self._SLACK, w.warmup
        jumps = self._jumps(np.zeros(self.n, dtype=np.int64), warmup + self._CHUNK)
        reach = min(warmup, w.n_cells - w._forcing_cell)
        start = self._start + w._forcing_cell
        self._buffer[:, start:start + reach] = jumps[:, warmup - 1::-1][:, :reach]
        self._t0[:], self._column, self._table = warmup, 0, jumps[:, warmup:]
        self._observe(np.zeros(self.n))
        self.episode_cost[:] = 0.0
        return self.state

    def _jumps(self, t0: np.ndarray, count: int) -> np.ndarray:
        """The forcing's jumps F / a at steps t0 .. t0 + count - 1 of every channel (n, count),
        in one vectorised sine: F(t) summed over the harmonics in `Forcing`'s order (Python's
        `sum` starts from 0, and 0 + x = x), divided by the speed as `Advection.apply` does."""
        time = (t0[:, None] + np.arange(count)) * self.world.dt
        total = 0.0
        for j in range(self.world.harmonics):
            total = total + self.amplitudes[:, j, None] * np.sin(
                2.0 * math.pi * self.frequencies[:, j, None] * time + self.phases[:, j, None])
        return total / self.world.speed

    def _refill(self) -> None:
        """The forcing table of the next `_CHUNK` steps."""
        self._t0, self._column = self.t, 0
        self._table = self._jumps(self._t0, self._CHUNK)

    def apply(self, controls: np.ndarray) -> np.ndarray:
        """Advance every channel one step with actuator levels `controls` (n,), saturated at
        +/- max_control; the new observations (n, variables)."""
        w = self.world
        c = np.asarray(controls, dtype=np.float64)
        if c.shape != (self.n,):
            raise WorldError(f"VecAdvection.apply needs {self.n} finite controls, got "
                             f"{controls!r}")
        if not np.abs(c).max() <= w.max_control:  # NaN fails the comparison too
            if not np.isfinite(c).all():
                raise WorldError(f"VecAdvection.apply needs {self.n} finite controls, got "
                                 f"{controls!r}")
            c = np.minimum(np.maximum(c, -w.max_control), w.max_control)
        if self._table is None or self._column == self._CHUNK:
            self._refill()
        jump = self._table[:, self._column]
        self._column += 1
        if self._start == 0:  # out of slack: move the fields back to the buffer's end
            self._buffer[:, self._SLACK:] = self._buffer[:, :w.n_cells]
            self._start = self._SLACK
        self._start -= 1  # the exact CFL-1 upwind shift
        s, buffer = self._start, self._buffer
        buffer[:, s] = 0.0  # nothing enters at x = 0
        buffer[:, s + w._forcing_cell] += jump
        buffer[:, s + w._actuator_cell] += c / w.speed
        self.episode_cost += self._observe(c)
        return self.state

    def _observe(self, c: np.ndarray) -> np.ndarray:
        """Fill `state` from the fields and the controls `c` just applied; the costs."""
        w, s, buffer = self.world, self._start, self._buffer
        window = buffer[:, s + w._window.start:s + w._window.stop]
        cost = np.sqrt(_row_dots(window) * w.dx)
        state = self.state
        probes = self._probes
        state[:, :-2] = (buffer[:, s + probes] if isinstance(probes, np.ndarray) else
                         buffer[:, s + probes.start:s + probes.stop:probes.step])
        state[:, -2] = c
        state[:, -1] = cost
        return cost

    def step(self, effectors: np.ndarray) -> np.ndarray:
        """Apply discrete actuator level numbers `effectors` (n,)."""
        index = np.asarray(effectors)
        if index.shape != (self.n,) or not np.issubdtype(index.dtype, np.integer) \
                or index.min() < 0 or index.max() >= len(self._levels):
            raise WorldError(f"VecAdvection.step needs {self.n} level numbers in "
                             f"0..{len(self._levels) - 1}, got {effectors!r}")
        return self.apply(self._levels[index])

    def load(self, i: int, world: Advection) -> None:
        """Make channel `i` a copy of `world`'s current episode (field, forcing, time, cost)."""
        forcing = world.forcing
        self.u[i] = world.u
        self._t0, self._column, self._table = self.t, 0, None
        self._t0[i] = world.n
        self.frequencies[i], self.amplitudes[i], self.phases[i] = (
            forcing.frequencies, forcing.amplitudes, forcing.phases)
        self.state[i] = world.state
        self.episode_cost[i] = world.episode_cost

    def store(self, i: int, world: Advection) -> None:
        """Write channel `i` back into `world` (its field, time, observation and episode
        cost; the forcing too), so `world.trial_measure()` measures the channel's episode."""
        world.u[:] = self.u[i]
        world.n = int(self.t[i])
        world.forcing = Forcing(*(tuple(float(v) for v in a[i])
                                  for a in (self.frequencies, self.amplitudes, self.phases)))
        world.state = tuple(float(v) for v in self.state[i])
        world.episode_cost = float(self.episode_cost[i])
