"""VMAS scenarios behind the ``VecEnv`` contract, keeping VMAS's own batching.

Named ``vmas/SCENARIO`` (``locfacmac.envs.external``); env settings are the scenario's
keyword arguments, besides this adapter's own ``max_steps`` (the episode limit, 100 by
default: VMAS scenarios run forever unless told), ``rewards`` and ``actions``.

- ``num_envs`` copies are one VMAS ``Environment`` stepped in one call.
- ``actions="discrete"`` (the default) gives VMAS's discrete actions; ``"continuous"`` (or
  VMAS's own ``continuous_actions=True``) its Box actions.  Continuous actions are given
  here as shares of each component's VMAS range, every one in [-1, 1] (-1 is the range's
  low end, +1 its high end: ``-u_range`` to ``u_range`` for forces, 0 to 1 for a
  communication channel), so that one bound fits every scenario.
- Rewards are per agent.  Where the scenario has a switch between a shared and a per-agent
  reward (``shared_rew``, ``share_reward``, ``shared_reward``), the adapter turns it to
  per-agent, unless the setting is given.  A scenario without one gives every agent the
  same shared reward, which is no local reward; it is refused unless ``rewards="shared"``
  says to split it evenly (each agent gets 1/N, so their sum is the global reward).
- Observations are zero-padded to the widest agent's; the global state is all
  observations side by side.
- VMAS moves every copy on each step; copies whose episode has ended keep the observation
  they ended with and earn nothing, as the contract's ``disabled`` mode says.
- No true graph: discovery finds one.  VMAS keeps its world in tensors whose first axis is
  the copies (the entities' states, the scenario's shaping terms), so the adapter saves
  and restores copies by finding every such tensor (``snapshot`` / ``restore``), and
  rollout-mode discovery works here too.
"""

from __future__ import annotations

import importlib
import inspect
import warnings
from functools import cache
from typing import Any, ClassVar

import numpy as np
import torch
from matplotlib.patches import Circle
from torch import Tensor

from groundwork.configs import positive_int
from groundwork.errors import InvalidInput
from locfacmac.envs.adapting import action_ranges, draw_seeds, external_entry, import_module
from locfacmac.envs.base import CLOCKS, VecEnv, action_kind
from locfacmac.envs.drawing import figure_to_array, new_figure

LOCAL_SWITCHES = ("shared_rew", "share_reward", "shared_reward")  # True: one reward for all
REWARDS = ("local", "shared")
MAX_STEPS = 100


def scenario_names() -> list[str]:
    import vmas

    lists = ("scenarios", "mpe_scenarios", "debug_scenarios")
    return sorted({name for attr in lists for name in getattr(vmas, attr, [])})


@cache
def scenario_class(scenario: str, owner: str) -> type:
    scenarios = importlib.import_module("vmas.scenarios")
    if scenario not in scenario_names():
        raise InvalidInput(
            f"environment {owner!r}: VMAS has no scenario {scenario!r}; it has {', '.join(scenario_names())}"
        )
    return scenarios.load(f"{scenario}.py").Scenario


def reward_switch(scenario_cls: type) -> str | None:
    """The scenario's shared-or-local reward setting, read from its ``make_world``."""
    try:
        source = inspect.getsource(scenario_cls.make_world)
    except (OSError, TypeError):
        return None
    return next((key for key in LOCAL_SWITCHES if f'"{key}"' in source or f"'{key}'" in source), None)


class VmasEnv(VecEnv):
    """``num_envs`` copies of one VMAS scenario (see the module docstring)."""

    name = "vmas"
    copy_state: ClassVar[dict[str, int] | None] = {}  # declared: snapshot() finds the tensors

    def __init__(
        self,
        scenario: str,
        num_envs: int,
        seed: int,
        *,
        name: str = "vmas",
        max_steps: int = MAX_STEPS,
        rewards: str = "local",
        actions: str = "discrete",
        continuous_actions: bool | None = None,
        device: str | torch.device = "cpu",
        autoreset_mode: str = "next_step",
        **settings: Any,
    ) -> None:
        super().__init__(num_envs, seed, device=device, autoreset_mode=autoreset_mode)
        self.name = name
        positive_int(name, "max_steps", max_steps)
        if rewards not in REWARDS:
            raise InvalidInput(f"{name}: rewards must be one of {', '.join(REWARDS)}, got {rewards!r}")
        import vmas

        cls = scenario_class(scenario, name)
        switch = reward_switch(cls)
        if switch is not None:
            settings.setdefault(switch, rewards == "shared")
        elif rewards == "local":
            raise InvalidInput(
                f"{name}: this scenario gives every agent one shared reward and has no local one "
                f"(no {', '.join(LOCAL_SWITCHES)} setting); --env-arg rewards='\"shared\"' splits it evenly"
            )
        self._split = rewards == "shared"
        continuous = action_kind(name, actions) == "continuous"
        if continuous_actions is not None:  # VMAS's own name for the same choice
            if not isinstance(continuous_actions, bool) or (continuous and not continuous_actions):
                raise InvalidInput(
                    f"{name}: continuous_actions must be true or false and agree with actions={actions!r}, "
                    f"got {continuous_actions!r}"
                )
            continuous = continuous_actions
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.world = vmas.make_env(
                cls(), num_envs, device=self.device, continuous_actions=continuous, seed=seed, **settings
            )
        unused = [str(w.message) for w in caught if "passed but not used" in str(w.message)]
        if unused:
            raise InvalidInput(f"{name}: {unused[0].split(' This will')[0]}")
        self.episode_limit = max_steps
        self.n_agents = self.world.n_agents
        if continuous:
            self.n_actions, self.action_dim = 0, self._action_size()
        else:
            self.n_actions = self._action_count()
        self._widths = self._observation_widths()
        self.obs_dim = max(self._widths)
        self.state_dim = self.n_agents * self.obs_dim
        self._obs = torch.zeros(num_envs, self.n_agents, self.obs_dim, device=self.device)
        # one step of no-ops makes the tensors VMAS creates on a world's first step (the
        # actions, the scenario's reward terms), so every snapshot holds the same fields;
        # the reset after it starts the first episode
        shape = (num_envs, self.n_agents, self.action_dim) if self.continuous else (num_envs, self.n_agents)
        self.world.step(
            self._vmas_actions(
                torch.zeros(shape, dtype=torch.float if self.continuous else torch.long, device=self.device)
            )
        )
        self._reset_copies(self._all)

    def _action_count(self) -> int:
        counts = {
            agent.name: int(space.n) for agent, space in zip(self.world.agents, self.world.action_space)
        }
        if (
            any(not hasattr(space, "n") for space in self.world.action_space)
            or len(set(counts.values())) != 1
        ):
            raise InvalidInput(
                f"{self.name}: agents need one Discrete action count each and the same one, got {counts}"
            )
        return next(iter(counts.values()))

    def _action_size(self) -> int:
        """Every agent's Box action size (one for all), and the ranges its [-1, 1] maps to."""
        mid, half = action_ranges(
            self.name, {agent.name: space for agent, space in zip(self.world.agents, self.world.action_space)}
        )
        self._action_mid = torch.from_numpy(mid).to(self.device)  # [N, D]
        self._action_half = torch.from_numpy(half).to(self.device)
        return int(mid.shape[1])

    def _vmas_actions(self, actions: Tensor) -> list[Tensor]:
        """``[B, N]`` integers or ``[B, N, D]`` shares in [-1, 1] as VMAS takes them: one
        tensor per agent, continuous ones mapped onto the agent's ranges."""
        if self.continuous:
            actions = self._action_mid + actions * self._action_half
        return list(actions.transpose(0, 1).contiguous().unbind(0))

    def _observation_widths(self) -> list[int]:
        widths = []
        for agent, space in zip(self.world.agents, self.world.observation_space):
            if getattr(space, "shape", None) is None or len(space.shape) != 1:
                raise InvalidInput(
                    f"{self.name}: agent {agent.name!r} observes a {type(space).__name__}; this adapter "
                    "takes flat Box observations only"
                )
            widths.append(int(space.shape[0]))
        return widths

    def _write_obs(self, observations: list[Tensor], rows: Tensor) -> None:
        every = bool(rows.all())  # the usual case: a plain copy, no select
        for j, (obs, width) in enumerate(zip(observations, self._widths)):
            if every:
                self._obs[:, j, :width] = obs
            else:
                self._obs[:, j, :width] = torch.where(rows[:, None], obs.float(), self._obs[:, j, :width])

    def _reset_copies(self, mask: Tensor) -> None:
        # VMAS draws from its own process-wide random state; seeding it from this env's
        # generator on every reset makes the env's seed (and a checkpoint of the generator)
        # decide the episodes, whatever else in the process uses VMAS.
        self.world.seed(draw_seeds(self.generator, 1)[0])
        if bool(mask.all()):
            self._write_obs(self.world.reset(), mask)
            return
        for i in mask.nonzero().flatten().tolist():
            self.world.reset_at(i, return_observations=False)
        self._write_obs(self.world.get_from_scenario(True, False, False, False), mask)

    def _advance(self, actions: Tensor, live: Tensor) -> tuple[Tensor, Tensor]:
        obs, rewards, done, _ = self.world.step(self._vmas_actions(actions))
        self._write_obs(obs, live)
        rewards = torch.stack(rewards, dim=-1).float()
        if self._split:
            rewards = rewards / self.n_agents
        return rewards * live[:, None], done & live

    # ------------------------------------------------------------------ copies
    def _owners(self) -> dict[str, Any]:
        """The objects that hold the VMAS world's tensors, by a name that is the same in
        every env of this scenario."""
        owners: dict[str, Any] = {"adapter": self, "env": self.world, "scenario": self.world.scenario}
        entities = self.world.world.entities
        for entity in entities:
            owners[entity.name], owners[f"{entity.name}.state"] = entity, entity.state
            if getattr(entity, "action", None) is not None:
                owners[f"{entity.name}.action"] = entity.action
            # what an entity carries that keeps state of its own between steps: an agent's
            # velocity controller (its PID's last error and integral, which multi_give_way's
            # agents steer by), its dynamics.  Left out, a restored copy started from another
            # copy's controller and rollout discovery found effects of the previous agent it
            # intervened on (xi_ij > 0 for every i < j, exactly 0 for i > j)
            for attribute, value in vars(entity).items():
                if hasattr(value, "__dict__") and not isinstance(value, Tensor) and value not in entities:
                    if value is not self.world.world and f"{entity.name}.{attribute}" not in owners:
                        owners[f"{entity.name}.{attribute}"] = value
        return owners

    def _batch_tensors(self) -> dict[str, tuple[Any, str]]:
        """Every tensor whose first axis is the copies: ``owner.attribute -> (owner, attribute)``."""
        found = {}
        for prefix, owner in self._owners().items():
            for attribute, value in vars(owner).items():
                if isinstance(value, Tensor) and value.dim() >= 1 and value.shape[0] == self.num_envs:
                    if prefix != "adapter" or attribute == "_obs":
                        found[f"{prefix}.{attribute}"] = (owner, attribute)
        return found

    def snapshot(self, rows: Tensor | None = None) -> dict[str, Tensor]:
        rows = torch.arange(self.num_envs, device=self.device) if rows is None else rows
        snap = {name: getattr(self, name).index_select(0, rows).clone() for name in CLOCKS}
        for key, (owner, attribute) in self._batch_tensors().items():
            snap[key] = getattr(owner, attribute).index_select(0, rows).clone()
        return snap

    def restore(self, snap: dict[str, Tensor]) -> None:
        # a world that has stepped holds tensors a fresh one makes only on its first step
        # (the actions, the scenario's reward terms): every one in the snapshot is set
        owners = self._owners()
        rows = {int(v.shape[0]) for v in snap.values()}
        missing = set(self._batch_tensors()) - set(snap)
        unknown = {k for k in snap if k not in CLOCKS and k.rpartition(".")[0] not in owners}
        if rows != {self.num_envs} or missing or unknown or not set(CLOCKS) <= set(snap):
            raise InvalidInput(
                f"{self.name}: a snapshot of {sorted(rows)} copies does not fit this env of {self.num_envs} "
                f"copies (missing {sorted(missing)[:3]}, unknown {sorted(unknown)[:3]})"
            )
        for key, value in snap.items():
            if key in CLOCKS:
                setattr(self, key, value.clone())
            else:
                prefix, _, attribute = key.rpartition(".")
                setattr(owners[prefix], attribute, value.clone())

    def observe(self) -> Tensor:
        return self._obs.clone()

    def _state_from(self, obs: Tensor) -> Tensor:
        return obs.reshape(self.num_envs, -1)

    def render_frame(self, index: int = 0) -> np.ndarray:
        """VMAS's own picture where it can draw (pyglet and a display); otherwise every
        entity as a disc at its position, drawn here."""
        try:
            frame = self.world.render(mode="rgb_array", env_index=index)
        except Exception:  # no display, no OpenGL: VMAS cannot draw here
            frame = None
        if frame is not None:
            return np.ascontiguousarray(np.asarray(frame, dtype=np.uint8)[..., :3])
        return self._draw_entities(index)

    def _draw_entities(self, index: int) -> np.ndarray:
        fig = new_figure(4.0, 4.0)
        ax = fig.add_axes((0.05, 0.05, 0.9, 0.9))
        agents = set(map(id, self.world.agents))
        for entity in self.world.world.entities:
            x, y = entity.state.pos[index, :2].tolist()
            radius = float(getattr(entity.shape, "radius", 0.05))
            colour = np.asarray(entity.color, dtype=float).reshape(-1)[:3]
            is_agent = id(entity) in agents
            ax.add_patch(
                Circle((x, y), radius, facecolor=colour, alpha=0.9 if is_agent else 0.4, edgecolor="black")
            )
            if is_agent:
                ax.text(x, y, entity.name.split("_")[-1], ha="center", va="center", fontsize=6)
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(f"{self.name}, step {int(self.t[index])}", fontsize=8)
        return figure_to_array(fig)

    @property
    def physics_state(self) -> Tensor:
        """``[B, N, 2]``: the agents' positions (a copy; VMAS owns its state)."""
        return torch.stack([agent.state.pos for agent in self.world.agents], dim=1).clone()


def vmas_spec(name: str) -> Any:
    """The registry entry of ``vmas/SCENARIO``."""
    scenario = name.removeprefix("vmas/")
    import_module("vmas", name, "the VMAS adapter needs it: pip install 'locfacmac[vmas]'")
    scenario_class(scenario, name)

    def copies(*, num_envs: int, seed: int, **settings: Any) -> VecEnv:
        return VmasEnv(scenario, num_envs, seed, name=name, **settings)

    return external_entry(name, copies, f"VMAS scenario {scenario}", None, f"VMAS scenario {scenario}")
