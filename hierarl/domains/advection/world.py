"""`Advection`: active flow control of a 1-D advected wave (the thesis's environment).

Physics: u_t + a u_x = f(x, t) + c(x, t) on [0, L] (L = 50 m), at rest at t = 0, nothing
entering at x = 0. The forcing is a point source at `forcing_at` (5 m), f = F(t) delta(x - x_f),
with F(t) = sum_k A_k sin(2 pi nu_k t + phi_k) drawn at every reset; the actuator is a point
source at `actuator_at` (18.2 m), c = C(t) delta(x - x_c), C the agent's control. Across a point
source a steady wave jumps by F / a, so a forcing of amplitude A makes a wave of amplitude A / a.

Discretisation: N cells of width dx = L / N at x_i = i dx, time step dt = dx / a (CFL 1). The
first-order upwind scheme u_i <- u_i - (a dt / dx)(u_i - u_{i-1}) + dt s_i is then an exact
shift by one cell plus the sources (a delta source is 1/dx in its cell):

    u_i^{n+1} = u_{i-1}^n + (F^n [i = i_f] + C^n [i = i_c]) / a

so the discrete wave is transported without numerical diffusion or dispersion, and control
can cancel it exactly: the uncontrolled wave arriving at the actuator at step n left the
forcing D = i_c - i_f steps earlier, and C^n = -F^{n-D} (the forcing inverted and delayed by the
travel time) makes u = 0, bit for bit, everywhere downstream of the actuator. That is the
oracle (`cancelling_control`). Source positions are snapped to the grid (`positions`); the
oracle is exact for the snapped system, whatever N.

Observation (the `StateSpace`, every variable continuous): the wave at 6 probes upstream of
the actuator (`probe_0` ... `probe_5`), the control last applied (`control`) and the cost: the
L2 norm of u over the window [20, 30] m, sqrt(sum u_i^2 dx) (`cost`). The field itself is
hidden, so the observation is not a Markov state: the world has no pure `model`, and
`set_state` accepts only the current observation.

Actions: effector k applies the actuator level `levels[k]` (`levels` evenly spaced levels in
[-max_control, max_control], for the Q-learners); `apply(control)` applies any level in that
range (for continuous-action learners and the model-based controller); the actuator saturates
at +/- max_control.

Episodes: `reset` draws the forcing and runs `warmup` uncontrolled steps (by default until the
wave has reached the far end of the window), so every episode starts with the window full and
the goal `{cost: 0}` does not hold at the start.

Measure: the episode cost J = sum of `cost` over the episode's steps. `reference_costs(steps)`
returns J with no control (J0) and with the oracle (J*: the wave already between actuator and
window end when the episode starts still crosses the window, which no control can change), and
`cost_reduction(J)` = (J0 - J) / (J0 - J*) is the fraction of the oracle's cost reduction
achieved: 1 for the oracle, 0 for doing nothing, negative for control that makes things worse.
This is the world's efficiency. Step-count efficiency (`min_steps`) does not apply: the oracle
reaches cost 0 once the window has flushed, at the same step whatever the learner did before,
so `min_steps` is None and `TrialRun` records `trial_measure()` instead (its `measure` field):
the episode cost, the references and the cost reduction of every trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hierarl.errors import WorldError
from hierarl.state import StateSpace, StateVar
from hierarl.worlds.base import Effector, GoalValues, State, World

__all__ = ["Advection", "Forcing"]


@dataclass(frozen=True)
class Forcing:
    """One episode's forcing F(t) = sum_k amplitudes[k] sin(2 pi frequencies[k] t + phases[k])."""

    frequencies: tuple[float, ...]
    amplitudes: tuple[float, ...]
    phases: tuple[float, ...]

    def __call__(self, t: float) -> float:
        return sum(a * math.sin(2.0 * math.pi * f * t + p)
                   for f, a, p in zip(self.frequencies, self.amplitudes, self.phases))


def _check_range(name: str, value: Sequence[float], low: float) -> tuple[float, float]:
    try:
        lo, hi = float(value[0]), float(value[1])
    except (TypeError, ValueError, IndexError):
        raise WorldError(f"Advection.{name} must be a (low, high) pair, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi):
        raise WorldError(f"Advection.{name} must be finite with {low} <= low <= high, "
                         f"got {tuple(value)!r}")
    return lo, hi


class Advection(World):
    """Cancel a harmonic wave, advected at `speed`, with an actuator between forcing and window.

    Parameters
    ----------
    n_cells : int >= 50
        Grid cells over `length`; dt = length / n_cells / speed.
    length, speed : float > 0
        Domain length (m) and advection speed a (m/s).
    forcing_at, actuator_at : float
        Positions (m) of the forcing and the actuator, forcing upstream of the actuator.
    probes : sequence of float
        Probe positions (m), strictly between forcing and actuator (6 by default, 12.2 ... 17.2).
    window : (float, float)
        Cost window (m), downstream of the actuator.
    frequency, amplitude : (low, high)
        Each harmonic's frequency (Hz) and amplitude are drawn uniformly from these at reset,
        its phase from [0, 2 pi).
    harmonics : int >= 1
        Harmonics in the forcing (1: the thesis's simple harmonic perturbation).
    levels : int >= 2
        Discrete actuator levels (the effectors).
    max_control : float > 0 or None
        Actuator saturation; default harmonics x the largest amplitude, so the oracle never
        saturates.
    episode_steps : int >= 1
        Steps per episode (the Gymnasium adapter's truncation, `TrialRun`'s `max_steps`);
        default `n_cells` (50 s at 500 cells).
    warmup : int >= 0 or None
        Uncontrolled steps run by `reset`; default until the wave reaches the window's end.
    """

    name = "advection"
    fully_observed = False
    quality = "cost_reduction"
    """The `trial_measure` entry that is this world's quality (comparisons judge by it)."""

    def __init__(self, n_cells: int = 500, *, length: float = 50.0, speed: float = 1.0,
                 forcing_at: float = 5.0, actuator_at: float = 18.2,
                 probes: Sequence[float] = (12.2, 13.2, 14.2, 15.2, 16.2, 17.2),
                 window: tuple[float, float] = (20.0, 30.0),
                 frequency: tuple[float, float] = (0.05, 0.15),
                 amplitude: tuple[float, float] = (0.5, 1.0), harmonics: int = 1,
                 levels: int = 11, max_control: float | None = None,
                 episode_steps: int | None = None, warmup: int | None = None):
        def integer(name: str, value: object, low: int) -> int:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise WorldError(f"Advection.{name} must be an integer >= {low}, got {value!r}")
            return int(value)

        def positive(name: str, value: object) -> float:
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise WorldError(f"Advection.{name} must be a finite number > 0, got {value!r}")
            return float(value)

        self.n_cells = integer("n_cells", n_cells, 50)
        self.length, self.speed = positive("length", length), positive("speed", speed)
        self.dx = self.length / self.n_cells
        self.dt = self.dx / self.speed
        self.harmonics = integer("harmonics", harmonics, 1)
        self.frequency = _check_range("frequency", frequency, 0.0)
        self.amplitude = _check_range("amplitude", amplitude, 0.0)
        n_levels = integer("levels", levels, 2)
        self.max_control = (positive("max_control", max_control) if max_control is not None
                            else self.harmonics * max(self.amplitude[1], 1e-12))

        def cell(name: str, x: float) -> int:
            if not (isinstance(x, (int, float)) and 0.0 <= x < self.length):
                raise WorldError(f"Advection.{name} must be a position in [0, {self.length:g}) m, "
                                 f"got {x!r}")
            return min(int(round(x / self.dx)), self.n_cells - 1)

        self._forcing_cell = cell("forcing_at", forcing_at)
        self._actuator_cell = cell("actuator_at", actuator_at)
        if not self._forcing_cell < self._actuator_cell:
            raise WorldError(f"Advection: forcing_at ({forcing_at} m) must be upstream of "
                             f"actuator_at ({actuator_at} m) by at least one cell ({self.dx:g} m)")
        self._probe_cells = tuple(cell("probes", p) for p in probes)
        if len(self._probe_cells) < 1 or not all(
                self._forcing_cell < p < self._actuator_cell for p in self._probe_cells):
            raise WorldError(f"Advection.probes must be one or more positions strictly between "
                             f"forcing ({forcing_at} m) and actuator ({actuator_at} m) on the grid "
                             f"of {self.dx:g} m, got {tuple(probes)!r}")
        lo, hi = _check_range("window", window, 0.0)
        self._window = slice(cell("window", lo), cell("window", hi) + 1)
        if not self._window.start > self._actuator_cell:
            raise WorldError(f"Advection.window {window!r} must lie downstream of the actuator "
                             f"({actuator_at} m)")
        self.delay = self._actuator_cell - self._forcing_cell
        """Steps the wave takes from forcing to actuator: the oracle's delay."""
        self.episode_steps = (integer("episode_steps", episode_steps, 1)
                              if episode_steps is not None else self.n_cells)
        self.warmup = (integer("warmup", warmup, 0) if warmup is not None
                       else self._window.stop - self._forcing_cell)
        self.levels = tuple(float(v) for v in np.linspace(-self.max_control, self.max_control,
                                                          n_levels))
        wave = self.harmonics * self.amplitude[1] / self.speed       # largest upstream |u|
        down = wave + self.max_control / self.speed                   # largest downstream |u|
        width = (self._window.stop - self._window.start) * self.dx
        self.space = StateSpace(
            [StateVar(f"probe_{k}", -wave, wave, discrete=False,
                      doc=f"u at {p * self.dx:g} m") for k, p in enumerate(self._probe_cells)]
            + [StateVar("control", -self.max_control, self.max_control, discrete=False,
                        doc="actuator level applied at the last step"),
               StateVar("cost", 0.0, down * math.sqrt(width) + 1e-9, discrete=False,
                        doc=f"L2 norm of u over [{lo:g}, {hi:g}] m")])
        self.effectors = tuple(Effector(f"c={v:+.3g}", k, f"actuator level {v:+.4g}")
                               for k, v in enumerate(self.levels))
        self.u = np.zeros(self.n_cells)
        self.forcing = Forcing((0.0,) * self.harmonics, (0.0,) * self.harmonics,
                               (0.0,) * self.harmonics)
        self.n = 0
        self.episode_cost = 0.0
        """Sum of `cost` over the steps since the last reset (the warm-up excluded)."""
        super().__init__()

    def __repr__(self) -> str:
        return (f"Advection(n_cells={self.n_cells}, harmonics={self.harmonics}, "
                f"frequency={self.frequency}, amplitude={self.amplitude}, "
                f"levels={len(self.levels)}, max_control={self.max_control:g})")

    # -- geometry ----------------------------------------------------------------------------
    @property
    def positions(self) -> dict[str, object]:
        """Grid positions (m) of forcing, actuator, probes and the cost window, as snapped."""
        return {"forcing": self._forcing_cell * self.dx, "actuator": self._actuator_cell * self.dx,
                "probes": tuple(p * self.dx for p in self._probe_cells),
                "window": (self._window.start * self.dx, (self._window.stop - 1) * self.dx)}

    @property
    def default_goal(self) -> GoalValues:
        """No wave in the window (never held for long without control; trials end at a cap)."""
        return {"cost": 0.0}

    # -- dynamics ----------------------------------------------------------------------------
    def _sample_start(self, rng: np.random.Generator) -> State:
        k = self.harmonics
        self.forcing = Forcing(tuple(float(v) for v in rng.uniform(*self.frequency, k)),
                               tuple(float(v) for v in rng.uniform(*self.amplitude, k)),
                               tuple(float(v) for v in rng.uniform(0.0, 2.0 * math.pi, k)))
        self.u[:] = 0.0
        self.n = 0
        for _ in range(self.warmup):
            self.apply(0.0)
        self.episode_cost = 0.0
        return self._observe(0.0)  # the last warm-up step's observation; with no warm-up, rest's

    def _observe(self, control: float) -> State:
        u = self.u
        w = u[self._window]
        cost = math.sqrt(float(w @ w) * self.dx)
        return tuple(float(u[p]) for p in self._probe_cells) + (control, cost)

    def apply(self, control: float) -> State:
        """Advance one step with actuator level `control` (saturated at +/- max_control)."""
        if not math.isfinite(control):
            raise WorldError(f"Advection.apply: control must be finite, got {control!r}")
        c = min(max(float(control), -self.max_control), self.max_control)
        u = self.u
        f = self.forcing(self.n * self.dt)
        u[1:] = u[:-1]                       # the exact CFL-1 upwind shift
        u[0] = 0.0                           # nothing enters at x = 0
        u[self._forcing_cell] += f / self.speed
        u[self._actuator_cell] += c / self.speed
        self.n += 1
        self.state = state = self._observe(c)
        self.episode_cost += state[-1]
        return state

    def step(self, effector: int) -> State:
        """Apply discrete actuator level number `effector`."""
        try:
            return self.apply(self.levels[effector])
        except (IndexError, TypeError):
            raise WorldError(f"advection has effectors 0..{len(self.levels) - 1} (levels "
                             f"{self.levels}), got {effector!r}") from None

    def _transition(self, state: State, effector: int) -> State:
        raise WorldError("Advection has no model from an observation: the probes do not "
                         "determine the hidden wave field")

    def set_state(self, state: Sequence[float]) -> State:
        """Only the current observation is accepted (the hidden field cannot be rebuilt)."""
        if tuple(state) != self.state:
            raise WorldError("Advection.set_state accepts only the current observation; the "
                             "wave field is hidden state, so reset(rng) starts an episode")
        return self.state

    def min_steps(self, state: Sequence[float], goal: GoalValues) -> int | None:
        return None

    # -- the oracle --------------------------------------------------------------------------
    def cancelling_control(self) -> float:
        """The oracle's control for the next step: the forcing inverted, delayed by `delay`."""
        m = self.n - self.delay
        return -self.forcing(m * self.dt) if m >= 0 else 0.0

    def reference_costs(self, steps: int | None = None) -> tuple[float, float]:
        """(J0, J*): costs of this episode's first `steps` steps (default: as many as taken
        so far) with no control and with the cancelling control, from the same warm-up."""
        steps = self.n - self.warmup if steps is None else steps
        twin = object.__new__(Advection)
        twin.__dict__.update(self.__dict__)
        totals = []
        for oracle in (False, True):
            twin.u, twin.n = np.zeros(self.n_cells), 0
            for _ in range(self.warmup):
                twin.apply(0.0)
            twin.episode_cost = 0.0
            for _ in range(steps):
                twin.apply(twin.cancelling_control() if oracle else 0.0)
            totals.append(twin.episode_cost)
        return totals[0], totals[1]

    def trial_measure(self) -> dict[str, float]:
        """This episode so far: its cost, the two references over as many steps, and the
        fraction of the oracle's cost reduction achieved (`TrialRun` records it; None while
        no control could have reached the window yet)."""
        reference = self.reference_costs()
        reducible = reference[0] > reference[1]  # not in the first steps: control needs time
        return {"episode_cost": self.episode_cost, "no_control_cost": reference[0],
                "oracle_cost": reference[1],
                "cost_reduction": (self.cost_reduction(self.episode_cost, reference)
                                   if reducible else None)}

    @staticmethod
    def cost_reduction(cost: float, reference: tuple[float, float]) -> float:
        """(J0 - J) / (J0 - J*): the fraction of the oracle's cost reduction achieved."""
        j0, j_star = reference
        if not (math.isfinite(cost) and j0 > j_star):
            raise WorldError(f"cost reduction needs a finite cost and J0 > J*, got cost={cost!r}, "
                             f"reference={reference!r}")
        return (j0 - cost) / (j0 - j_star)

    # -- rendering ---------------------------------------------------------------------------
    def figure(self):
        """A matplotlib `Figure` of the wave now, with forcing, actuator, probes and cost
        window (`render(path)` writes it as SVG or PNG)."""
        from matplotlib.figure import Figure

        pos = self.positions
        x = np.arange(self.n_cells) * self.dx
        fig = Figure(figsize=(8, 3))
        ax = fig.add_subplot()
        ax.axvspan(*pos["window"], color="tab:red", alpha=0.12, label="cost window")
        ax.plot(x, self.u, color="tab:blue", lw=1.2, label="u(x)")
        ax.axvline(pos["forcing"], color="grey", ls=":", label="forcing")
        ax.axvline(pos["actuator"], color="tab:green", lw=2, label="actuator")
        ax.plot(pos["probes"], [self.u[p] for p in self._probe_cells], "o", color="tab:red",
                label="probes")
        ax.set(xlabel="x (m)", ylabel="u", title=f"t = {self.n * self.dt:.1f} s, "
               f"cost {self.state[-1]:.3g}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
        fig.tight_layout()
        return fig
