"""`CancellingController`: model-based flow control, the planner's counterpart in `Advection`.

Where the means-ends planner learns a difference table and plans over it, this controller
learns a transport model from what it observes and then applies the control that model says
cancels the wave. It knows the geometry (where its probes, its actuator and the cost window
are: `Advection.positions`) and nothing of the dynamics: speed, grid, delays and gains are
identified by least squares from its own interactions.

1. Delay and transport gain (control off). Over the last `fit_steps` observations, for every
   probe j and lag d, the least-squares gain g of probe_j(n) ~ g probe_0(n - d); the lag with
   the smallest residual is the delay d_j between probe 0 and probe j. Delay per metre tau is
   the least-squares slope through the origin of d_j against the probe spacing, and the
   transport decay kappa the slope of -log g_j (0 for pure advection). The wave arriving at
   the actuator is then predicted as exp(-kappa dx) probe_last(n + 1 - D), D = round(tau dx),
   dx the distance from the last probe to the actuator.
2. Actuator gain. The cancelling control is C = -G x (predicted arriving wave) for the unknown
   gain G of the actuator (the speed a, in `Advection`). The window's cost under a constant G
   is |1 - G / G*| times the uncontrolled cost, which the probe history predicts up to a
   constant: Lhat(n)^2 = sum of probe_last(n - d)^2 over the delays d that map onto the window.
   The ratio s(G) = sum cost Lhat / sum Lhat^2 is measured with control off and with two trial
   gains, each held until the window has flushed; s(G)^2 / s(0)^2 = (1 - G / G*)^2 is a
   quadratic in G, fitted by least squares through the three points; its minimum is G*.
3. Control: C = -G* exp(-kappa dx) probe_last(n + 1 - D) from then on, in every later trial
   (steps before D observations of a trial exist apply 0: the controller has no memory of the
   wave that was already between probe and actuator at the start).

Identification takes about one 500-step episode of the default world; after it the controller
reaches the oracle's cost reduction up to those first D steps of each episode.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from hierarl.agent import AgentFactory, GoalAgent, TrialOutcome
from hierarl.errors import PlanningError, SpecError
from hierarl.domains.advection.world import Advection
from hierarl.worlds.base import World

__all__ = ["CancellingController", "CancellingControllerAgent", "TransportModel"]


@dataclass(frozen=True)
class TransportModel:
    """What identification found: delay per metre, decay per metre, actuator gain."""

    steps_per_metre: float
    decay_per_metre: float
    actuator_gain: float | None = None


@dataclass(frozen=True)
class CancellingController(AgentFactory):
    """Builds `CancellingControllerAgent` for a `TrialRun` on an `Advection` world.

    fit_steps : int >= 10
        Observations per least-squares delay fit.
    max_lag : int >= 1 or None
        Largest lag (steps) searched between probe 0 and the farthest probe; default a quarter
        of what an episode leaves beside the fit, (max_steps - fit_steps) // 4, which assumes
        the wave crosses the probes within that (50 of 115 steps in the default world), so
        that identification fits in one episode.
    samples : int >= 5
        Flushed-window observations per gain measurement.
    trial_gains : (float, float)
        The two trial gains, as fractions of the gain that would saturate the actuator on the
        largest probe reading seen; distinct, in (0, 1].
    """

    fit_steps: int = 40
    max_lag: int | None = None
    samples: int = 30
    trial_gains: tuple[float, float] = (0.3, 0.7)
    name = "cancelling-controller"

    def __post_init__(self) -> None:
        def integer(field: str, low: int) -> None:
            v = getattr(self, field)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise SpecError(f"CancellingController.{field}: got {v!r}; valid values are "
                                f"integers >= {low}")
        integer("fit_steps", 10)
        if self.max_lag is not None:
            integer("max_lag", 1)
        integer("samples", 5)
        g = self.trial_gains
        if not (len(g) == 2 and all(isinstance(x, numbers.Real) and 0 < x <= 1 for x in g)
                and g[0] != g[1]):
            raise SpecError(f"CancellingController.trial_gains: got {g!r}; valid values are two "
                            f"distinct fractions in (0, 1]")

    def supports(self, world: World) -> str | None:
        return (None if isinstance(world, Advection) else
                "the cancelling controller needs a continuous-control flow world with probe "
                "positions (Advection)")

    def __call__(self, world: World, rng: np.random.Generator,
                 max_steps: int) -> "CancellingControllerAgent":
        return CancellingControllerAgent(world, self, max_steps)


class CancellingControllerAgent(GoalAgent):
    """The trial agent: identifies the model in its first trial(s), then cancels; retargeted
    to another channel it keeps the model it identified."""

    def __init__(self, world: World, spec: CancellingController, max_steps: int):
        reason = spec.supports(world)
        if reason is not None:
            raise SpecError(f"CancellingController: {reason}, got {world.name}")
        self.spec, self.max_steps = spec, max_steps
        self._set_task(world, None)
        self._max_lag = spec.max_lag or (max_steps - spec.fit_steps) // 4
        if self._max_lag < 1:
            raise SpecError(f"CancellingController: episodes of {max_steps} steps leave no lag "
                            f"to search beside fit_steps={spec.fit_steps}; lower fit_steps")
        pos = world.positions
        self._probes = np.asarray(pos["probes"], dtype=float)
        if len(self._probes) < 2:
            raise SpecError("CancellingController needs at least two probes to identify a delay")
        self._actuator, self._window = float(pos["actuator"]), pos["window"]
        self.model: TransportModel | None = None
        self._ratios: list[tuple[float, float]] = []  # (gain, cost ratio s(gain)) measured
        self._gains: list[float] = []
        self.interactions = 0
        self.identified_after: int | None = None
        """Interactions when the actuator gain was identified (None before)."""

    # -- identification ------------------------------------------------------------------
    def _fit_transport(self, probes: np.ndarray) -> TransportModel:
        n, fit = len(probes), self.spec.fit_steps
        y0 = probes[:, 0]
        delays, gains = [], []
        for j in range(1, probes.shape[1]):
            y = probes[n - fit:, j]
            best = None
            for d in range(0, min(self._max_lag, n - fit) + 1):
                x = y0[n - fit - d:n - d]
                xx = float(x @ x)
                if xx <= 1e-300:
                    continue
                g = float(x @ y) / xx
                residual = float(((y - g * x) ** 2).sum())
                if best is None or residual < best[0]:
                    best = (residual, d, g)
            if best is None:
                raise PlanningError("CancellingController: the probes saw no wave to identify "
                                    "a delay from")
            delays.append(best[1])
            gains.append(best[2])
        spacing = self._probes[1:] - self._probes[0]
        tau = float(np.dot(delays, spacing) / np.dot(spacing, spacing))
        gains = np.asarray(gains)
        kappa = (float(np.dot(-np.log(gains), spacing) / np.dot(spacing, spacing))
                 if np.all(gains > 0) else 0.0)
        if not (math.isfinite(tau) and tau > 0 and math.isfinite(kappa)):
            raise PlanningError(f"CancellingController: identified delay {tau!r} steps/m, "
                                f"decay {kappa!r}/m; the wave does not travel toward the actuator")
        return TransportModel(tau, kappa)

    def _geometry(self, model: TransportModel) -> None:
        tau, last = model.steps_per_metre, self._probes[-1]
        self._delay = max(1, int(round(tau * (self._actuator - last))))
        self._gain_to_actuator = math.exp(-model.decay_per_metre * (self._actuator - last))
        self._window_delays = (int(round(tau * (self._window[0] - last))),
                               int(round(tau * (self._window[1] - last))))
        self._flush = int(round(tau * (self._window[1] - self._actuator))) + 1

    def _predicted_norm(self, last: np.ndarray, n: int) -> float:
        lo, hi = self._window_delays
        seg = last[n - hi:n - lo + 1]
        return math.sqrt(float(seg @ seg))

    def _ratio(self, last: np.ndarray, costs: np.ndarray, ns: range) -> float:
        lhat = np.array([self._predicted_norm(last, n) for n in ns])
        c = costs[list(ns)]
        return float(c @ lhat) / float(lhat @ lhat)

    # -- one trial -------------------------------------------------------------------------
    def _next_phase(self, history: list[tuple], k: int) -> None:
        """Advance identification at observation k of this trial, if the data allow."""
        spec, last = self.spec, len(self._probes) - 1
        if self.model is None:
            if k + 1 >= self._max_lag + spec.fit_steps + 1:
                self.model = self._fit_transport(np.asarray(history)[:, :last + 1])
                self._geometry(self.model)
            return
        # a gain's ratio needs `samples` observations whose window has flushed under it and
        # whose predicted norm has probe history in this trial
        ready = k >= max(self._hold_start + self._flush, self._window_delays[1]) + spec.samples
        if self.model.actuator_gain is not None or not ready:
            return
        hist = np.asarray(history)
        ratio = self._ratio(hist[:, last], hist[:, -1], range(k + 1 - spec.samples, k + 1))
        if not self._ratios:
            peak = float(np.abs(hist[:, last]).max())
            saturating = self.world.max_control / (peak * self._gain_to_actuator)
            self._gains = [0.0] + [f * saturating for f in spec.trial_gains]
        self._ratios.append((self._gains[len(self._ratios)], ratio))
        self._hold_start = k
        if len(self._ratios) == 3:
            g, r = np.array(self._ratios).T
            a, b, _ = np.polyfit(g, (r / r[0]) ** 2, 2)
            if not (a > 0 and math.isfinite(b)):
                raise PlanningError(f"CancellingController: the cost does not fall and rise "
                                    f"with the gain (fit {a:.3g} G^2 + {b:.3g} G); no "
                                    f"cancelling gain identified")
            self.model = TransportModel(self.model.steps_per_metre,
                                        self.model.decay_per_metre, float(-b / (2 * a)))
            self.identified_after = self.interactions + k

    def _gain(self) -> float | None:
        """The gain to apply now: None (control off) before the trial gains are known."""
        if self.model is None:
            return None
        if self.model.actuator_gain is not None:
            return self.model.actuator_gain
        return self._gains[len(self._ratios)] if self._ratios else None

    def run_trial(self, start: tuple, trial: int) -> TrialOutcome:
        """One episode of `max_steps` steps; identification goes on across episodes."""
        world, last = self.world, len(self._probes) - 1
        history = [start]
        self._hold_start = 0  # a hold restarts with each episode: the window starts full
        for k in range(self.max_steps):
            self._next_phase(history, k)
            gain = self._gain()
            control = 0.0
            if gain and k + 1 - self._delay >= 0:
                control = -gain * self._gain_to_actuator * history[k + 1 - self._delay][last]
            history.append(world.apply(control))
        self.interactions += self.max_steps
        identified = self.model is not None and self.model.actuator_gain is not None
        return TrialOutcome(self.max_steps, self.max_steps, False,
                            info={"identified": identified})
