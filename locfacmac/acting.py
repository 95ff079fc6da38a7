"""Choosing actions while collecting episodes: greedy or epsilon-greedy over a recurrent net.

Both learners act the same way: the argmax of their recurrent per-agent net (Q-values for
the value learner, actor logits for the actor-critic one), with probability epsilon
replaced by a uniform random action.  Epsilon anneals linearly (paper's table).
"""

from __future__ import annotations

import torch
from torch import Tensor

from locfacmac.learners.inputs import InputSpec
from locfacmac.networks import AgentNet


def epsilon_at(t_env: int, start: float, finish: float, anneal_steps: int) -> float:
    """Linear from ``start`` at step 0 to ``finish`` at ``anneal_steps``, then constant."""
    fraction = min(1.0, t_env / anneal_steps)
    return start + fraction * (finish - start)


def exploration_draws(
    shape: torch.Size, n_actions: int, generator: torch.Generator | None, device: torch.device | str = "cpu"
) -> tuple[Tensor, Tensor]:
    """The two draws of epsilon-greedy play, in the actor's order: the uniforms that decide
    who explores (``u < epsilon``) and the random actions they take.  At epsilon 1 every
    action is the random one, so uniform play can skip the net and stay draw-for-draw equal."""
    cpu = generator.device if generator is not None else "cpu"
    u = torch.rand(shape, generator=generator, device=cpu)
    random = torch.randint(0, n_actions, shape, generator=generator, device=cpu)
    return u.to(device), random.to(device)  # drawn on the CPU: one stream, whatever the device


class AgentActor:
    """Acts for ``B`` copies at once, carrying each agent's GRU state, last action and the
    step of its episode (episodes start together at :meth:`reset`)."""

    def __init__(self, net: AgentNet, inputs: InputSpec) -> None:
        self.net, self.inputs, self.n_actions = net, inputs, inputs.n_actions
        self.hidden: Tensor | None = None
        self.last: Tensor | None = None
        self.t: Tensor | None = None

    def reset(self, batch: int) -> None:
        self.hidden = self.net.initial_state(batch)  # [B, N, H]
        self.last = None
        self.t = torch.zeros(batch, dtype=torch.long, device=self.hidden.device)  # [B]

    @torch.no_grad()
    def __call__(self, obs: Tensor, epsilon: float = 0.0, generator: torch.Generator | None = None) -> Tensor:
        """``obs [B, N, D] -> actions [B, N]`` (int64)."""
        if self.hidden is None or self.hidden.shape[0] != obs.shape[0]:
            self.reset(obs.shape[0])
        inputs = self.inputs.step(obs, self.last, self.t)
        self.t = self.t + 1
        out, self.hidden = self.net(inputs, self.hidden)
        actions = out.argmax(-1)  # [B, N]
        if epsilon > 0:
            u, random = exploration_draws(actions.shape, self.n_actions, generator, actions.device)
            actions = torch.where(u < epsilon, random, actions)
        self.last = actions
        return actions
