"""The torch parts of `DQNJoints` (imported only when an agent is built: torch is the
`baselines` extra): the network with one 3-way head per joint, and one gradient step."""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

__all__ = ["JointHeadsNet", "build", "td_step", "soft_update", "q_values"]


class JointHeadsNet(nn.Module):
    """A shared ReLU MLP and one linear head of 3 Q values (+v, -v, 0) per joint.

    Every head is built with the network (so that its initial weights come from the same
    seed whenever the curriculum unlocks it); a head that is not active receives no gradient,
    so it is frozen until then and unlocking it leaves the trained heads' outputs as they were.
    """

    def __init__(self, inputs: int, hidden: Sequence[int], joints: int):
        super().__init__()
        layers: list[nn.Module] = []
        width = inputs
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.trunk = nn.Sequential(*layers)
        self.heads = nn.ModuleList(nn.Linear(width, 3) for _ in range(joints))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q values, shape (batch, joints, 3)."""
        z = self.trunk(obs)
        return torch.stack([head(z) for head in self.heads], dim=1)


def build(seed: int, inputs: int, hidden: Sequence[int], joints: int, learning_rate: float
          ) -> tuple[JointHeadsNet, JointHeadsNet, torch.optim.Adam]:
    """Online network, its target copy and Adam, initialised from `seed` without touching
    the caller's global torch generator. torch runs on one thread (process-wide, as the SB3
    agents set it): a parallel reduction may sum in another order, and on a 3 x 50 MLP one
    thread is also the fastest."""
    torch.set_num_threads(1)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        online = JointHeadsNet(inputs, hidden, joints)
    target = JointHeadsNet(inputs, hidden, joints)
    target.load_state_dict(online.state_dict())
    for p in target.parameters():
        p.requires_grad_(False)
    return online, target, torch.optim.Adam(online.parameters(), lr=learning_rate)


def td_step(online: JointHeadsNet, target: JointHeadsNet, optimizer: torch.optim.Adam,
            obs, actions, rewards, next_obs, bootstrap, gamma: float,
            active: Sequence[int]) -> float:
    """One Adam step on the mean over the batch and the active joints of
    `(r + gamma * bootstrap * max_a' Q_target_j(s', a') - Q_j(s, a_j))^2`, the thesis's loss
    with each joint's head backed up independently; the loss, as a float."""
    obs_t, next_t = torch.from_numpy(obs), torch.from_numpy(next_obs)
    cols = torch.as_tensor(list(active), dtype=torch.long)
    taken = torch.from_numpy(actions)[:, cols]
    q = online(obs_t)[:, cols, :].gather(2, taken.unsqueeze(2)).squeeze(2)
    with torch.no_grad():
        best = target(next_t)[:, cols, :].max(dim=2).values
        goal = (torch.from_numpy(rewards).unsqueeze(1)
                + gamma * torch.from_numpy(bootstrap).unsqueeze(1) * best)
    loss = ((goal - q) ** 2).mean()
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def soft_update(online: JointHeadsNet, target: JointHeadsNet, tau: float) -> None:
    """theta_target <- tau * theta_online + (1 - tau) * theta_target."""
    with torch.no_grad():
        for p, t in zip(online.parameters(), target.parameters()):
            t.lerp_(p, tau)


def q_values(net: JointHeadsNet, obs) -> "list[list[float]]":
    """Q values of one observation, one row of 3 per joint, without a graph."""
    with torch.no_grad():
        return net(torch.from_numpy(obs).unsqueeze(0))[0].tolist()
