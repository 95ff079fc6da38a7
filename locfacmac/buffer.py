"""Whole-episode replay: B episodes collected side by side and a preallocated ring buffer.

Episodes are stored padded to ``episode_limit`` with a ``mask`` of the steps that
happened, so a sampled batch is a handful of tensor slices (no per-episode Python).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from locfacmac.env_faults import check_finite, env_call
from locfacmac.envs.base import VecEnv


@dataclass
class EpisodeBatch:
    """``B`` episodes padded to ``T`` steps (``obs``/``state`` have the final T+1-th entry)."""

    obs: Tensor  # [B, T+1, N, obs_dim]
    state: Tensor  # [B, T+1, state_dim]
    actions: Tensor  # [B, T, N] int64, or [B, T, N, D] float32 where actions are continuous
    rewards: Tensor  # [B, T, N] local rewards
    terminated: Tensor  # [B, T] 1.0 on the step the episode terminated
    mask: Tensor  # [B, T] 1.0 on steps that belong to the episode
    # Pieces of episodes (``EpisodeBuffer.sample_chunks``) also carry where each piece
    # starts in its episode, the action taken just before it (-1 at an episode's start:
    # the "last action" input of its first step), and the steps the losses count (those
    # after the burn-in).  Whole episodes leave them None: start 0, no action, every step.
    start: Tensor | None = None  # [B] int64
    prev_action: Tensor | None = None  # [B, N] int64 ([B, N, D] float32, zeros at a start)
    loss_mask: Tensor | None = None  # [B, T]

    @property
    def size(self) -> int:
        return self.actions.shape[0]

    @property
    def input_lengths(self) -> Tensor:
        """``[B]`` observations per episode: its steps plus the final observation."""
        return self.mask.sum(1).long() + 1

    def trimmed(self) -> EpisodeBatch:
        """The same episodes cut to the longest one among them."""
        T = int(self.mask.sum(1).max().item()) if self.size else 0
        T = max(T, 1)
        return EpisodeBatch(
            self.obs[:, : T + 1],
            self.state[:, : T + 1],
            self.actions[:, :T],
            self.rewards[:, :T],
            self.terminated[:, :T],
            self.mask[:, :T],
        )


STORED = ("obs", "state", "actions", "rewards", "terminated", "mask")  # what the buffer keeps per episode


Act = Callable[[Tensor, Tensor, int], Tensor]


def action_shape(action_dim: int) -> tuple[int, ...]:
    """The shape of one agent's action: ``()`` for a discrete one, ``(D,)`` for a continuous one."""
    return (action_dim,) if action_dim else ()


def action_dtype(action_dim: int) -> torch.dtype:
    return torch.float32 if action_dim else torch.long


def collect_episodes(env: VecEnv, act: Act, seed: int | None = None) -> EpisodeBatch:
    """Run one episode in each of the env's ``B`` copies at once.

    ``act(obs [B,N,obs_dim], state [B,state_dim], t) -> actions [B,N]``.  The env must
    use ``autoreset_mode="disabled"``: copies that finish early freeze until every copy
    is done, and their remaining steps are masked out.  ``seed`` reseeds the env first.
    The env's own errors and non-finite values are :class:`EnvFailed` (``env_faults``).
    """
    if env.autoreset_mode != "disabled":
        raise ValueError("collect_episodes needs an env built with autoreset_mode='disabled'")
    B, T, N, dev = env.num_envs, env.episode_limit, env.n_agents, env.device
    obs_buf = torch.zeros(B, T + 1, N, env.obs_dim, device=dev)
    state_buf = torch.zeros(B, T + 1, env.state_dim, device=dev)
    actions = torch.zeros(
        B, T, N, *action_shape(env.action_dim), dtype=action_dtype(env.action_dim), device=dev
    )
    rewards = torch.zeros(B, T, N, device=dev)
    terminated = torch.zeros(B, T, device=dev)
    mask = torch.zeros(B, T, device=dev)
    obs, state = env_call(env, "reset", env.reset, seed)
    obs_buf[:, 0], state_buf[:, 0] = obs, state
    running = torch.ones(B, dtype=torch.bool, device=dev)
    for t in range(T):
        chosen = act(obs, state, t)
        obs, state, r, term, trunc, _ = env_call(env, "a step", env.step, chosen)
        actions[:, t], rewards[:, t] = chosen, r
        terminated[:, t] = (term & running).float()
        mask[:, t] = running.float()
        obs_buf[:, t + 1], state_buf[:, t + 1] = obs, state
        running = running & ~(term | trunc)
        if not bool(running.any()):
            break
    check_finite(env, rewards=rewards, observations=obs_buf, state=state_buf)
    return EpisodeBatch(obs_buf, state_buf, actions, rewards, terminated, mask)


class EpisodeBuffer:
    """A ring of ``capacity`` episodes in preallocated tensors; uniform sampling.

    With ``reserve`` > 0, up to that many episodes in which some agent got a nonzero
    reward are kept past their turn: a new episode replaces the oldest of the others (the
    oldest rewarding ones once more than ``reserve`` of them are held).  Dependency
    discovery uses it where rewards are rare, so the few rewarding episodes stay to be
    learned from."""

    def __init__(
        self,
        capacity: int,
        episode_limit: int,
        n_agents: int,
        obs_dim: int,
        state_dim: int,
        *,
        reserve: int = 0,
        device: str | torch.device = "cpu",
        action_dim: int = 0,
    ) -> None:
        C, T, N = capacity, episode_limit, n_agents
        dev = self.device = torch.device(device)
        self.capacity = capacity
        self.reserve = reserve
        self.age = torch.zeros(
            C, dtype=torch.long, device=dev
        )  # insertion order of each slot's episode (reserve only)
        self.rewarding = torch.zeros(C, dtype=torch.bool, device=dev)
        self.inserted = 0
        # empty, not zeros: every insert writes whole padded episodes and only written
        # slots are ever read, so memory is touched only as the buffer fills
        self.storage = EpisodeBatch(
            obs=torch.empty(C, T + 1, N, obs_dim, device=dev),
            state=torch.empty(C, T + 1, state_dim, device=dev),
            actions=torch.empty(
                C, T, N, *action_shape(action_dim), dtype=action_dtype(action_dim), device=dev
            ),
            rewards=torch.empty(C, T, N, device=dev),
            terminated=torch.empty(C, T, device=dev),
            mask=torch.empty(C, T, device=dev),
        )
        self.cursor = 0  # next slot to write
        self.count = 0  # episodes held

    @classmethod
    def for_env(cls, env: VecEnv, capacity: int, *, reserve: int = 0) -> EpisodeBuffer:
        """A buffer of ``capacity`` episodes shaped for ``env``'s episodes, on its device."""
        return cls(
            capacity,
            env.episode_limit,
            env.n_agents,
            env.obs_dim,
            env.state_dim,
            reserve=reserve,
            device=env.device,
            action_dim=env.action_dim,
        )

    def __len__(self) -> int:
        return self.count

    def insert(self, episodes: EpisodeBatch) -> None:
        k = episodes.size
        arange = torch.arange(k, device=self.device)
        slots = (self.cursor + arange) % self.capacity if not self.reserve else self._replaced(k)
        for name in STORED:
            getattr(self.storage, name)[slots] = getattr(episodes, name)
        if self.reserve:
            self.age[slots] = self.inserted + arange
            self.rewarding[slots] = episodes.rewards.flatten(1).ne(0).any(1)
        self.inserted += k
        self.cursor = int((self.cursor + k) % self.capacity)
        self.count = min(self.capacity, self.count + k)

    def _replaced(self, k: int) -> Tensor:
        """The slots ``k`` new episodes go to: free ones first, then the oldest unprotected."""
        if self.count + k <= self.capacity:
            return torch.arange(self.count, self.count + k, device=self.device)
        held = torch.arange(self.capacity, device=self.device) < self.count
        protected = self.rewarding & held
        extra = int(protected.sum()) - self.reserve
        if extra > 0:  # too many rewarding episodes: the oldest of them lose their place
            kept = protected.nonzero().squeeze(1)
            protected[kept[torch.argsort(self.age[kept])[:extra]]] = False
        order = self.age + protected.long() * (self.inserted + 1)  # unprotected first, oldest first
        order[~held] = -1  # free slots before anything held
        return torch.argsort(order)[:k]

    def sample(self, batch_size: int, generator: torch.Generator) -> EpisodeBatch:
        """``batch_size`` distinct episodes (all of them if fewer are held), trimmed."""
        slots, T = self._sampled_slots(batch_size, generator)
        return self._slice(slots, T)

    def sample_with_partners(
        self, batch_size: int, generator: torch.Generator
    ) -> tuple[EpisodeBatch, EpisodeBatch]:
        """The episodes :meth:`sample` draws (the same draws) and, cut to the same steps,
        each one's partner: the episode held in the next slot of the ring.  A partner stays
        the same for as long as both episodes are held, whichever batch draws them."""
        slots, T = self._sampled_slots(batch_size, generator)
        return self._slice(slots, T), self._slice((slots + 1) % self.count, T)

    def _sampled_slots(self, batch_size: int, generator: torch.Generator) -> tuple[Tensor, int]:
        if self.count == 0:
            raise ValueError("cannot sample from an empty buffer")
        take = min(batch_size, self.count)
        slots = torch.randperm(self.count, generator=generator, device=generator.device)[:take].to(
            self.device
        )
        return slots, max(int(self.storage.mask.index_select(0, slots).sum(1).max()), 1)

    def sample_chunks(
        self, batch_size: int, length: int, burn_in: int, generator: torch.Generator
    ) -> EpisodeBatch:
        """``batch_size`` pieces of ``length`` learning steps (plus up to ``burn_in`` steps
        before them, on which the recurrent nets only warm up), drawn with replacement so
        that every stored step is equally likely to be learned from: an episode of ``n``
        steps is picked with weight ``n + length - 1`` and its learning window starts
        uniformly in ``[-(length - 1), n - 1]``, clipped to the episode."""
        if self.count == 0:
            raise ValueError("cannot sample from an empty buffer")
        s = self.storage
        T = s.mask.shape[1]
        # drawn where the generator lives, so a seed gives the same pieces on any device
        lengths = s.mask[: self.count].sum(1).long().to(generator.device)  # [n]
        weights = (lengths + length - 1).double()
        episodes = torch.multinomial(weights, batch_size, replacement=True, generator=generator)
        n = lengths[episodes]
        u = torch.rand(batch_size, generator=generator, dtype=torch.float64, device=generator.device)
        start = (u * (n + length - 1)).long().clamp(max=n + length - 2) - (length - 1)  # [B]
        episodes, n, start = episodes.to(self.device), n.to(self.device), start.to(self.device)
        end = (start + length).clamp(max=n)  # exclusive
        learn_from = start.clamp(min=0)
        first = (learn_from - burn_in).clamp(min=0)
        L = length + burn_in
        idx = first[:, None] + torch.arange(L + 1, device=self.device)[None, :]  # [B, L+1]
        e = episodes[:, None]
        obs_idx = idx.clamp(max=T)
        act_idx = idx[:, :L].clamp(max=T - 1)
        mask = (idx[:, :L] < end[:, None]).float()
        loss_mask = mask * (idx[:, :L] >= learn_from[:, None]).float()
        prev = s.actions[episodes, (first - 1).clamp(min=0)]  # [B, N] (or [B, N, D])
        started = (first > 0).view(-1, *([1] * (prev.dim() - 1)))
        prev = torch.where(started, prev, torch.full_like(prev, 0 if prev.is_floating_point() else -1))
        actions = s.actions[e, act_idx]
        return EpisodeBatch(
            obs=s.obs[e, obs_idx],
            state=s.state[e, obs_idx],
            actions=actions * mask.to(actions.dtype).view(*mask.shape, *([1] * (actions.dim() - 2))),
            rewards=s.rewards[e, act_idx] * mask[..., None],
            terminated=s.terminated[e, act_idx] * mask,
            mask=mask,
            start=first,
            prev_action=prev,
            loss_mask=loss_mask,
        )

    def _slice(self, slots: Tensor, T: int) -> EpisodeBatch:
        """Episodes ``slots`` cut to ``T`` steps; slicing time first copies only what is kept."""
        s = self.storage
        return EpisodeBatch(
            *(x[:, : T + 1].index_select(0, slots) for x in (s.obs, s.state)),
            *(x[:, :T].index_select(0, slots) for x in (s.actions, s.rewards, s.terminated, s.mask)),
        )

    def state_dict(self) -> dict:
        """The held episodes packed to the steps they had (a checkpoint costs the steps
        stored, not ``capacity * episode_limit``).  What lies past an episode's end is
        never read by the learners, so it is not kept."""
        n, s = self.count, self.storage
        lengths = s.mask[:n].sum(1).long()  # [n]
        observed, acted = self._rows(lengths)
        data = {
            "obs": flat_rows(s.obs[:n], observed),
            "state": flat_rows(s.state[:n], observed),
            **{name: flat_rows(getattr(s, name)[:n], acted) for name in ("actions", "rewards", "terminated")},
        }
        saved = {"lengths": lengths, "data": data, "cursor": self.cursor, "count": n}
        if self.reserve:
            saved.update(age=self.age.clone(), rewarding=self.rewarding.clone(), inserted=self.inserted)
        return saved

    def load_state_dict(self, saved: dict) -> None:
        n, s = saved["count"], self.storage
        lengths = saved["lengths"].to(self.device)
        observed, acted = self._rows(lengths)
        for name in STORED:
            getattr(s, name)[:n] = 0
        for name, value in saved["data"].items():
            rows = observed if name in ("obs", "state") else acted
            target = getattr(s, name)[:n]
            target.view(-1, *target.shape[2:]).index_copy_(0, rows, value.to(self.device))
        s.mask[:n] = (torch.arange(s.mask.shape[1], device=self.device)[None, :] < lengths[:, None]).float()
        self.cursor, self.count = saved["cursor"], n
        if "age" in saved:
            self.age, self.rewarding, self.inserted = (
                saved["age"].to(self.device, copy=True),
                saved["rewarding"].to(self.device, copy=True),
                saved["inserted"],
            )

    def _rows(self, lengths: Tensor) -> tuple[Tensor, Tensor]:
        """Flat rows of the held slots' observations (t <= length) and steps (t < length)."""
        T = self.storage.mask.shape[1]
        t = torch.arange(T + 1, device=lengths.device)[None, :]
        observed = (t <= lengths[:, None]).flatten().nonzero().squeeze(1)
        acted = (t[:, :T] < lengths[:, None]).flatten().nonzero().squeeze(1)
        return observed, acted


def flat_rows(x: Tensor, rows: Tensor) -> Tensor:
    """``x [B, L, ...]`` -> ``[len(rows), ...]`` at flat rows ``rows`` of ``B * L``."""
    return x.reshape(-1, *x.shape[2:]).index_select(0, rows)
