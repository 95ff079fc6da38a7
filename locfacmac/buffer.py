"""Whole-episode replay: B episodes collected side by side and a preallocated ring buffer.

Episodes are stored padded to ``episode_limit`` with a ``mask`` of the steps that
happened, so a sampled batch is a handful of tensor slices (no per-episode Python).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import torch
from torch import Tensor

from locfacmac.envs.base import VecEnv


@dataclass
class EpisodeBatch:
    """``B`` episodes padded to ``T`` steps (``obs``/``state`` have the final T+1-th entry)."""

    obs: Tensor  # [B, T+1, N, obs_dim]
    state: Tensor  # [B, T+1, state_dim]
    actions: Tensor  # [B, T, N] int64
    rewards: Tensor  # [B, T, N] local rewards
    terminated: Tensor  # [B, T] 1.0 on the step the episode terminated
    mask: Tensor  # [B, T] 1.0 on steps that belong to the episode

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


Act = Callable[[Tensor, Tensor, int], Tensor]


def collect_episodes(env: VecEnv, act: Act, seed: int | None = None) -> EpisodeBatch:
    """Run one episode in each of the env's ``B`` copies at once.

    ``act(obs [B,N,obs_dim], state [B,state_dim], t) -> actions [B,N]``.  The env must
    use ``autoreset_mode="disabled"``: copies that finish early freeze until every copy
    is done, and their remaining steps are masked out.  ``seed`` reseeds the env first.
    """
    if env.autoreset_mode != "disabled":
        raise ValueError("collect_episodes needs an env built with autoreset_mode='disabled'")
    B, T, N, dev = env.num_envs, env.episode_limit, env.n_agents, env.device
    obs_buf = torch.zeros(B, T + 1, N, env.obs_dim, device=dev)
    state_buf = torch.zeros(B, T + 1, env.state_dim, device=dev)
    actions = torch.zeros(B, T, N, dtype=torch.long, device=dev)
    rewards = torch.zeros(B, T, N, device=dev)
    terminated = torch.zeros(B, T, device=dev)
    mask = torch.zeros(B, T, device=dev)
    obs, state = env.reset(seed)
    obs_buf[:, 0], state_buf[:, 0] = obs, state
    running = torch.ones(B, dtype=torch.bool, device=dev)
    for t in range(T):
        chosen = act(obs, state, t)
        obs, state, r, term, trunc, _ = env.step(chosen)
        actions[:, t], rewards[:, t] = chosen, r
        terminated[:, t] = (term & running).float()
        mask[:, t] = running.float()
        obs_buf[:, t + 1], state_buf[:, t + 1] = obs, state
        running = running & ~(term | trunc)
        if not bool(running.any()):
            break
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
            actions=torch.empty(C, T, N, dtype=torch.long, device=dev),
            rewards=torch.empty(C, T, N, device=dev),
            terminated=torch.empty(C, T, device=dev),
            mask=torch.empty(C, T, device=dev),
        )
        self.cursor = 0  # next slot to write
        self.count = 0  # episodes held

    def __len__(self) -> int:
        return self.count

    def insert(self, episodes: EpisodeBatch) -> None:
        k = episodes.size
        arange = torch.arange(k, device=self.device)
        slots = (self.cursor + arange) % self.capacity if not self.reserve else self._replaced(k)
        for f in fields(EpisodeBatch):
            getattr(self.storage, f.name)[slots] = getattr(episodes, f.name)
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
        if self.count == 0:
            raise ValueError("cannot sample from an empty buffer")
        take = min(batch_size, self.count)
        slots = torch.randperm(self.count, generator=generator, device=generator.device)[:take].to(
            self.device
        )
        T = max(int(self.storage.mask.index_select(0, slots).sum(1).max()), 1)
        return self._slice(slots, T)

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
        for f in fields(EpisodeBatch):
            getattr(s, f.name)[:n] = 0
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
