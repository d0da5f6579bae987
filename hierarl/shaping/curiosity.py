"""`RandomNetworkDistillation`: curiosity as an intrinsic reward (thesis section 2.6, after
Burda et al.'s random network distillation, RND), added to a base reward.

The thesis: "the target network is initialized with random weights and kept fixed. Only the
prediction network is trained to mimic the output of the target network", and "the (absolute
value of) difference provides immediately the intrinsic reward

    r_t^i = eta / 2 || phi_hat(s_t+1) - phi(s_t+1) ||_2^2        (2.18)

... The total reward provided at each step to the agent is the sum of the intrinsic and the
extrinsic reward r_t = r_t^i + r_t^e" (2.19). Here phi is the fixed random network, phi_hat the
predictor; after each reward the predictor takes one gradient step on that same squared error,
so a state visited often stops paying and a novel one pays.

numpy, not torch: the networks are tiny (the 8 observation variables -> `hidden` tanh units ->
`features` outputs), where a torch call's overhead exceeds the arithmetic; numpy needs no
`baselines` extra, so a Q-learner can be curious too; the weights are drawn from a numpy
Generator of the run's seed (not torch's process-wide one); and the reward pickles with a
checkpointed run.

Optimal policies: not preserved. The bonus is a new, non-stationary objective (it changes as
the predictor learns) that rewards visiting states the predictor has not yet learned; it
fades where the agent has been, so late in a run it is mostly the base reward.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from hierarl.errors import SpecError
from hierarl.shaping.rewards import Reward, _base_fn, _finite, _real

__all__ = ["RandomNetworkDistillation"]


def _layer(rng: np.random.Generator, fan_in: int, fan_out: int) -> tuple[np.ndarray, np.ndarray]:
    """Weights N(0, 1 / fan_in) and zero biases (LeCun's initialisation)."""
    return rng.normal(0.0, 1.0 / math.sqrt(fan_in), (fan_out, fan_in)), np.zeros(fan_out)


class RandomNetworkDistillation(Reward):
    """base + eta / 2 ||phi_hat(s') - phi(s')||^2; see the module docstring.

    base : a `Reward`, a `REWARDS` name or a `RewardFn` (the extrinsic reward)
    low, high : the state variables' bounds; states are scaled by them to [-1, 1]
    rng : the Generator both networks' initial weights are drawn from
    eta : float > 0, the intrinsic reward's scale (2.18)
    hidden, features : widths of the hidden layer and of the embedding phi
    learning_rate : float > 0, the predictor's gradient step
    """

    sees_states = True

    def __init__(self, base: object, *, low: Sequence[float], high: Sequence[float],
                 rng: np.random.Generator, eta: float = 1.0, hidden: int = 32,
                 features: int = 8, learning_rate: float = 0.01):
        self._fn, self._base_states = _base_fn("RandomNetworkDistillation", base)
        if not (_real(eta) and eta > 0):
            raise SpecError(f"RandomNetworkDistillation.eta: got {eta!r}; valid values are "
                            f"finite numbers > 0")
        if not (_real(learning_rate) and learning_rate > 0):
            raise SpecError(f"RandomNetworkDistillation.learning_rate: got {learning_rate!r}; "
                            f"valid values are finite numbers > 0")
        for name, width in (("hidden", hidden), ("features", features)):
            if isinstance(width, bool) or not isinstance(width, int) or width < 1:
                raise SpecError(f"RandomNetworkDistillation.{name}: got {width!r}; valid "
                                f"values are integers >= 1")
        if not isinstance(rng, np.random.Generator):
            raise SpecError(f"RandomNetworkDistillation.rng: got {rng!r}; valid values are "
                            f"numpy Generators (the run's seed)")
        self._low = np.asarray(low, dtype=float)
        self._span = np.maximum(np.asarray(high, dtype=float) - self._low, 1e-12)
        self.eta, self.learning_rate = float(eta), float(learning_rate)
        d = len(self._low)
        self.target = (*_layer(rng, d, hidden), *_layer(rng, hidden, features))
        """phi's (W1, b1, W2, b2), fixed."""
        self.predictor = [*_layer(rng, d, hidden), *_layer(rng, hidden, features)]
        """phi_hat's [W1, b1, W2, b2], trained."""

    @classmethod
    def on(cls, space, base: object, rng: np.random.Generator,
           **kwargs: object) -> "RandomNetworkDistillation":
        """The curiosity bonus over the variables of `space` (a `StateSpace`), on `base`."""
        return cls(base, low=space.low, high=space.high, rng=rng, **kwargs)

    def __repr__(self) -> str:
        return (f"RandomNetworkDistillation(eta={self.eta:g}, "
                f"learning_rate={self.learning_rate:g})")

    def scaled(self, state: Sequence[float]) -> np.ndarray:
        """A state as the networks see it: scaled by the bounds to [-1, 1]."""
        return 2.0 * (np.asarray(state, dtype=float) - self._low) / self._span - 1.0

    @staticmethod
    def embed(net: Sequence[np.ndarray], x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(phi(x), the hidden layer) of `net` = (W1, b1, W2, b2)."""
        w1, b1, w2, b2 = net
        h = np.tanh(w1 @ x + b1)
        return w2 @ h + b2, h

    def intrinsic(self, next_state: Sequence[float]) -> float:
        """eta / 2 ||phi_hat(s') - phi(s')||^2 with the predictor as it is now (no update)."""
        x = self.scaled(next_state)
        error = self.embed(self.predictor, x)[0] - self.embed(self.target, x)[0]
        return 0.5 * self.eta * float(error @ error)

    def __call__(self, before: float, after: float, steps: int,
                 state: tuple | None = None, next_state: tuple | None = None) -> float:
        base = (self._fn(before, after, steps, state, next_state) if self._base_states
                else self._fn(before, after, steps))
        bonus = self.intrinsic(next_state)
        self._train(self.scaled(next_state))
        return _finite("RandomNetworkDistillation", base + bonus)

    def _train(self, x: np.ndarray) -> None:
        """One gradient step of the predictor on 1/2 ||phi_hat(x) - phi(x)||^2."""
        w1, b1, w2, b2 = self.predictor
        out, h = self.embed(self.predictor, x)
        e = out - self.embed(self.target, x)[0]
        back = (w2.T @ e) * (1.0 - h * h)
        lr = self.learning_rate
        self.predictor = [w1 - lr * np.outer(back, x), b1 - lr * back,
                          w2 - lr * np.outer(e, h), b2 - lr * e]
