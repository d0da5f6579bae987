"""The network and the update of `DQNJoints`, in numpy: a shared ReLU MLP with one 3-way
linear head per joint, its soft-updated target copy, and one Adam step of the thesis's TD loss
with a hand-written backward pass.

Why numpy and not torch: the network is tiny (3 x 50 hidden units, a minibatch of 32), so a
step's cost was torch's per-operation overhead (autograd bookkeeping, dispatch, per-parameter
Adam loops), not arithmetic: 329 transitions per CPU second, ~6 CPU hours for the thesis's
measurement. Here a step is a fixed sequence of numpy calls on preallocated arrays (BLAS for
the matrix products, one vectorised Adam over all parameters at once); the agent needs no
extra. The torch learner it replaces survives only as the test oracle
(`tests/test_dqn_joints.py` checks one step against torch autograd and `torch.optim.Adam`).

What it computes, exactly as the torch version did:

* Layers are torch's `nn.Linear` (`y = x W + b`; W is stored input-major, (in, out), the
  transpose of torch's), initialised as torch does by default: weights and biases uniform in
  +-1/sqrt(fan_in), drawn from the run's generator (so every random choice of a run comes from
  its one seed), in torch's order (each layer's weight, then its bias; heads in joint order).
* The heads are the columns of one last layer, 3 per joint (+v, -v, hold), every head built
  with the network so that it starts from the same weights whenever the curriculum unlocks it.
* `td_step`: the mean over the batch and the active joints of
  `(r + gamma * bootstrap * max_a' Q_target_j(s', a') - Q_j(s, a_j))^2`, backed through the
  online network only; an inactive head's gradient is zero, so Adam (whose moments of it stay
  zero) leaves it exactly as it was: frozen until unlocked, as under torch.
* Adam with torch's defaults and its operation order: betas (0.9, 0.999), eps 1e-8, no weight
  decay, bias correction, one step count shared by every parameter (torch counts per tensor,
  but every tensor is stepped on every update, inactive heads with a zero gradient).
* `soft_update` is torch's `lerp_`.

Precision: float64 throughout. Not for accuracy (float32 is plenty for a DQN) but for
reproducibility: the matrix products go through BLAS, whose summation order can differ between
CPU kernels and builds, and in float64 such a difference is ~1e-16 relative instead of ~1e-7,
so it takes far longer to grow into another greedy choice; and with no casts between the
buffer, the network and Adam, every operation is one plain IEEE double operation. float64 costs
nothing measurable at these sizes (the per-call overhead dominates). What was checked of
BLAS's determinism is in `benchmarks/README.md` (`bench_dqn_joints.py`).

All parameters of a network live in one flat vector (`online`, `target`, Adam's `m` and `v`,
`grad`), with per-layer views into it, so that Adam and the soft update are a few vectorised
operations and the state pickles as five arrays.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["JointHeadsNet", "ADAM_BETAS", "ADAM_EPS"]

ADAM_BETAS = (0.9, 0.999)
"""Adam's moment decay rates (torch's defaults)."""

ADAM_EPS = 1e-8
"""Adam's denominator term (torch's default)."""


class JointHeadsNet:
    """The online and target networks of `DQNJoints`, Adam's state and the scratch arrays of
    one update.

    Parameters
    ----------
    rng : numpy Generator
        The run's generator; the initial weights are drawn from it.
    inputs : int
        Length of an observation.
    hidden : sequence of int
        Hidden layer widths.
    joints : int
        Number of heads (3 outputs each).
    learning_rate : float
        Adam's step size.
    """

    def __init__(self, rng: np.random.Generator, inputs: int, hidden: Sequence[int],
                 joints: int, learning_rate: float):
        widths = [inputs, *hidden]
        self.shapes: list[tuple[int, int]] = [*zip(widths[:-1], widths[1:]),
                                              (widths[-1], 3 * joints)]
        self.joints, self.learning_rate = joints, learning_rate
        size = sum(i * o + o for i, o in self.shapes)
        self.online, self.target = np.empty(size), np.empty(size)
        self.steps = 0  # Adam steps taken
        self.m, self.v = np.zeros(size), np.zeros(size)
        self._views()
        for (w, b), (fan_in, fan_out) in zip(self._online[:-1], self.shapes):
            bound = 1.0 / math.sqrt(fan_in)
            w[...] = rng.uniform(-bound, bound, (fan_out, fan_in)).T  # torch's (out, in)
            b[...] = rng.uniform(-bound, bound, fan_out)
        w, b = self._online[-1]
        bound = 1.0 / math.sqrt(self.shapes[-1][0])
        for j in range(joints):
            w[:, 3 * j:3 * j + 3] = rng.uniform(-bound, bound, (3, self.shapes[-1][0])).T
            b[3 * j:3 * j + 3] = rng.uniform(-bound, bound, 3)
        self.target[...] = self.online

    # -- state ----------------------------------------------------------------------------
    def _views(self) -> None:
        """The gradient, the scratch arrays that do not depend on a batch size (no batch's
        yet) and the layer views of `online`, `target` and `grad`, which are therefore only
        ever updated in place."""
        self.grad = np.zeros_like(self.online)
        self._flat = np.empty_like(self.online)  # Adam's and the soft update's temporary
        self._batch: dict[int, dict] = {}  # scratch per batch size (one in practice)
        self._columns: dict[tuple, np.ndarray] = {}  # the active joints, as an index array
        self._online, self._target = self.layers(self.online), self.layers(self.target)
        self._grad = self.layers(self.grad)

    def layers(self, params: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(W, b) views into the flat vector `params` (`online`, `target`, `grad`, `m`,
        `v`), one per layer, the heads' layer last; W is (in, out)."""
        views, at = [], 0
        for i, o in self.shapes:
            views.append((params[at:at + i * o].reshape(i, o), params[at + i * o:at + i * o + o]))
            at += i * o + o
        return views

    def head(self, joint: int, params: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Joint `joint`'s head, (W of shape (hidden, 3), b of 3), views into `params`
        (default: the online network)."""
        w, b = self.layers(self.online if params is None else params)[-1]
        return w[:, 3 * joint:3 * joint + 3], b[3 * joint:3 * joint + 3]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)  # scratch and views are rebuilt on load
        for name in ("grad", "_flat", "_batch", "_columns", "_online", "_target", "_grad"):
            del state[name]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._views()

    def _scratch(self, n: int) -> dict:
        """The preallocated arrays of a batch of `n` (built on its first use)."""
        s = self._batch.get(n)
        if s is None:
            s = self._batch[n] = {
                "online": [np.empty((n, o)) for _, o in self.shapes],
                "target": [np.empty((n, o)) for _, o in self.shapes],
                "delta": [np.empty((n, o)) for _, o in self.shapes],
                "mask": [np.empty((n, o), bool) for _, o in self.shapes[:-1]],
                "rows": np.arange(n)[:, None] * (3 * self.joints)}
        return s

    # -- forward --------------------------------------------------------------------------
    @staticmethod
    def _forward(layers: list, x: np.ndarray, acts: list[np.ndarray]) -> np.ndarray:
        """Fills `acts` with every layer's output (ReLU applied, but the last); the last."""
        h = x
        for (w, b), out in zip(layers[:-1], acts[:-1]):
            np.matmul(h, w, out=out)
            out += b
            np.maximum(out, 0.0, out=out)
            h = out
        w, b = layers[-1]
        np.matmul(h, w, out=acts[-1])
        acts[-1] += b
        return acts[-1]

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """The online network's Q values of one observation, shape (joints, 3): +v, -v,
        hold. Touches no parameter or Adam state (greedy tests rely on it)."""
        acts = self._scratch(1)["online"]
        return self._forward(self._online, obs[None, :], acts)[0].reshape(self.joints, 3).copy()

    # -- the update -----------------------------------------------------------------------
    def gradient(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                 next_obs: np.ndarray, bootstrap: np.ndarray, gamma: float,
                 active: Sequence[int]) -> float:
        """The TD loss of a batch (see the module docstring) at the current parameters, its
        gradient with respect to the online parameters left in `grad`; the loss."""
        n = len(obs)
        s = self._scratch(n)
        cols = self._columns.get(tuple(active))
        if cols is None:
            cols = self._columns[tuple(active)] = np.asarray(active, dtype=np.int64)
        q_all = self._forward(self._online, obs, s["online"])
        best = self._forward(self._target, next_obs, s["target"]).reshape(
            n, self.joints, 3)[:, cols, :].max(axis=2)
        goal = rewards[:, None] + gamma * bootstrap[:, None] * best
        index = s["rows"] + 3 * cols + actions[:, cols]  # (n, active): Q_j(s, a_j) in q_all
        diff = q_all.reshape(-1)[index] - goal
        flat = diff.reshape(-1)
        loss = float(np.dot(flat, flat)) / flat.size  # reported only: no step depends on it
        delta = s["delta"][-1]
        delta.fill(0.0)
        delta.reshape(-1)[index] = diff * (2.0 / diff.size)
        for k in range(len(self.shapes) - 1, -1, -1):
            below = s["online"][k - 1] if k else obs
            gw, gb = self._grad[k]
            np.matmul(below.T, delta, out=gw)
            np.add.reduce(delta, axis=0, out=gb)
            if k:
                back = s["delta"][k - 1]
                np.matmul(delta, self._online[k][0].T, out=back)
                mask = s["mask"][k - 1]
                np.greater(below, 0.0, out=mask)  # ReLU's derivative (0 at 0, as torch's)
                back *= mask
                delta = back
        return loss

    def td_step(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                next_obs: np.ndarray, bootstrap: np.ndarray, gamma: float,
                active: Sequence[int]) -> float:
        """One Adam step on the TD loss of a batch (`gradient`); the loss before the step.
        `actions` are head actions (0, 1, 2) per joint, shape (batch, joints)."""
        loss = self.gradient(obs, actions, rewards, next_obs, bootstrap, gamma, active)
        self._adam()
        return loss

    def _adam(self) -> None:
        """`torch.optim.Adam`'s single-tensor step, operation by operation."""
        beta1, beta2 = ADAM_BETAS
        g, m, v, t = self.grad, self.m, self.v, self._flat
        self.steps += 1
        np.subtract(g, m, out=t)  # m.lerp_(g, 1 - beta1)
        t *= 1.0 - beta1
        m += t
        v *= beta2  # v.mul_(beta2).addcmul_(g, g, value=1 - beta2)
        np.multiply(g, g, out=t)
        t *= 1.0 - beta2
        v += t
        step_size = self.learning_rate / (1.0 - beta1 ** self.steps)
        np.sqrt(v, out=t)  # denom = v.sqrt() / sqrt(bias_correction2) + eps
        t /= (1.0 - beta2 ** self.steps) ** 0.5
        t += ADAM_EPS
        np.divide(m, t, out=t)  # param.addcdiv_(m, denom, value=-step_size)
        t *= -step_size
        self.online += t

    def soft_update(self, tau: float) -> None:
        """target <- tau * online + (1 - tau) * target, as torch's `target.lerp_(online,
        tau)` rounds it (so tau = 1 copies exactly)."""
        t = self._flat
        np.subtract(self.online, self.target, out=t)
        if tau < 0.5:
            t *= tau
            self.target += t
        else:
            t *= 1.0 - tau
            np.subtract(self.online, t, out=self.target)
