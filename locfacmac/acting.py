"""Choosing actions while collecting episodes: greedy or epsilon-greedy over a recurrent net.

The discrete learners act the same way: the argmax of their recurrent per-agent net
(Q-values for the value learner, actor logits for the actor-critic one), with probability
epsilon replaced by a uniform random action.  Epsilon anneals linearly (paper's table).
Who explores is drawn per agent (the paper's), or per block of the partition
(``TrainConfig.exploration="block"``): then a block's members explore on the same steps,
so the joint deviations a group must try together come at epsilon, not epsilon squared.
Where actions are continuous the net's outputs pass through tanh, scaled to the bounds,
and Gaussian noise explores instead: ``epsilon`` is then its standard deviation as a
share of the bound (``TrainConfig.noise_start`` to ``noise_finish``), clipped to
``noise_clip`` where it is above 0.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from locfacmac.action_noise import gaussian_noise
from locfacmac.learners.inputs import InputSpec
from locfacmac.networks import AgentNet


def epsilon_at(t_env: int, start: float, finish: float, anneal_steps: int) -> float:
    """Linear from ``start`` at step 0 to ``finish`` at ``anneal_steps``, then constant."""
    fraction = min(1.0, t_env / anneal_steps)
    return start + fraction * (finish - start)


def exploration_at(config: Any, continuous: bool, t_env: int) -> float:
    """Epsilon at ``t_env`` of a ``TrainConfig``, or the noise's standard deviation where
    actions are continuous; both anneal over ``epsilon_anneal_steps``."""
    if continuous:
        return epsilon_at(t_env, config.noise_start, config.noise_finish, config.epsilon_anneal_steps)
    return epsilon_at(t_env, config.epsilon_start, config.epsilon_finish, config.epsilon_anneal_steps)


def exploration_draws(
    shape: torch.Size | tuple[int, int],
    n_actions: int,
    generator: torch.Generator | None,
    device: torch.device | str = "cpu",
    block_of: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """The two draws of epsilon-greedy play ``[B, N]``, in the actor's order: the uniforms
    that decide who explores (``u < epsilon``) and the random actions they take.  With
    ``block_of`` (``[N]``, each agent's block) one uniform per block is drawn and shared by
    its members.  At epsilon 1 every action is the random one, so uniform play can skip the
    net and stay draw-for-draw equal."""
    cpu = generator.device if generator is not None else "cpu"
    drawn = shape if block_of is None else (shape[0], int(block_of.max()) + 1)
    u = torch.rand(drawn, generator=generator, device=cpu)
    if block_of is not None:
        u = u[:, block_of.cpu()]
    random = torch.randint(0, n_actions, shape, generator=generator, device=cpu)
    return u.to(device), random.to(device)  # drawn on the CPU: one stream, whatever the device


def bounded(out: Tensor, bound: float) -> Tensor:
    """A deterministic actor's action from its net's output: tanh, scaled to the bounds."""
    return torch.tanh(out) * bound


class AgentActor:
    """Acts for ``B`` copies at once, carrying each agent's GRU state, last action and the
    step of its episode (episodes start together at :meth:`reset`).  ``block_of`` (``[N]``,
    ``Partition.block_of``): epsilon's draw of who explores is made per block.  ``sample``
    (a stochastic policy's ``(out, generator) -> actions``, the on-policy learner's): given
    a generator, the actor draws from the policy instead of exploring around its argmax;
    without one it acts by the mode, as greedy tests do."""

    def __init__(
        self,
        net: AgentNet,
        inputs: InputSpec,
        noise_clip: float = 0.0,
        block_of: Tensor | None = None,
        sample: Callable[[Tensor, torch.Generator], Tensor] | None = None,
    ) -> None:
        self.net, self.inputs, self.n_actions = net, inputs, inputs.n_actions
        # continuous actions: the exploration noise's clip (share of the bound; 0: none)
        self.noise_clip = noise_clip
        self.block_of = block_of
        self.sample = sample
        self.hidden: Tensor | None = None
        self.last: Tensor | None = None
        self.t: Tensor | None = None

    def reset(self, batch: int) -> None:
        self.hidden = self.net.initial_state(batch)  # [B, N, H]
        self.last = None
        self.t = torch.zeros(batch, dtype=torch.long, device=self.hidden.device)  # [B]

    @torch.no_grad()
    def __call__(self, obs: Tensor, epsilon: float = 0.0, generator: torch.Generator | None = None) -> Tensor:
        """``obs [B, N, D] -> actions [B, N]`` (int64), or ``[B, N, action_dim]`` (float32)
        where actions are continuous (``epsilon``: the noise's standard deviation)."""
        if self.hidden is None or self.hidden.shape[0] != obs.shape[0]:
            self.reset(obs.shape[0])
        inputs = self.inputs.step(obs, self.last, self.t)
        self.t = self.t + 1
        out, self.hidden = self.net(inputs, self.hidden)
        if self.sample is not None and generator is not None:
            self.last = self.sample(out, generator)
            return self.last
        if self.inputs.continuous:
            b = self.inputs.action_bound
            actions = bounded(out, b)
            if epsilon > 0:
                clip = self.noise_clip * b if self.noise_clip > 0 else None
                noise = gaussian_noise(actions.shape, epsilon * b, clip, generator, actions.device)
                actions = (actions + noise).clamp(-b, b)
            self.last = actions
            return actions
        actions = out.argmax(-1)  # [B, N]
        if epsilon > 0:
            u, random = exploration_draws(
                actions.shape, self.n_actions, generator, actions.device, self.block_of
            )
            actions = torch.where(u < epsilon, random, actions)
        self.last = actions
        return actions
