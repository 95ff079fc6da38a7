"""The xi that the pair critics are asked to learn, measured on the simulator.

The critics estimate ``E_s[max_{a_i} Var_{a_j} E[G_i | s, a_i, a_j]]``: the spread over
a_j of agent i's *expected* discounted local return under uniform play.  Rollout mode
measures ``E_s E_w[max Var_{a_j} G_i]`` instead, with the rest of play shared between the
copies that differ in a_j (common random numbers), which is larger.  This script gives
both from the same sampled states, and the share of worlds in which a_j moved G_i at all,
for the true graph's edges and for the other pairs, so a critic run's xi can be read
against the size of what it should have found.

The expected-return spread comes from two independent halves of the worlds of each
(state, a_i): the covariance over a_j of the two halves' means, which has no noise term
(non-edges come out at rounding level, not at a floor).

    python -m benchmarks.critic_target_xi [--env bcn] [--states 256] [--repeats 20]
        [--horizon 20] [--gamma 0.99] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np
import torch

from depgraph.rollouts import intervened_returns, sample_states
from locfacmac.envs import make_env


def measured(env_name: str, env_args: dict, states: int, repeats: int, horizon: int, gamma: float, seed: int):
    """``(rollout_xi, expected_xi, moved) [N, N]`` from ``states`` states, ``repeats`` worlds per a_i value."""
    generator = torch.Generator().manual_seed(seed)
    source = make_env(env_name, num_envs=states, seed=seed, **env_args)
    start = sample_states(source, generator)
    N, A = source.n_agents, source.n_actions
    worlds = repeats * A
    env = make_env(env_name, num_envs=states * worlds * A, seed=seed, autoreset_mode="disabled", **env_args)
    rollout, expected, moved = (np.zeros((N, N)) for _ in range(3))
    for j in range(N):
        env.restore({k: v.repeat_interleave(worlds * A, 0) for k, v in start.items()})
        first, returns = intervened_returns(env, j, states, worlds, horizon, gamma, generator, None)
        for i in range(N):
            if i == j:
                continue
            g = returns[..., i]  # [S, W, A]
            spreads, covariances = [], []
            for v in range(A):
                worlds_of_v = (first[:, :, i] == v).nonzero()[:, 1].view(states, -1)  # [S, repeats]
                gv = torch.gather(g, 1, worlds_of_v[..., None].expand(-1, -1, A))  # [S, repeats, A]
                half_1, half_2 = gv[:, ::2].mean(1), gv[:, 1::2].mean(1)
                centred_1 = half_1 - half_1.mean(-1, keepdim=True)
                centred_2 = half_2 - half_2.mean(-1, keepdim=True)
                covariances.append((centred_1 * centred_2).mean(-1))
                spreads.append(gv.var(-1, unbiased=False).mean(1))
            expected[i, j] = torch.stack(covariances, -1).amax(-1).mean().item()
            rollout[i, j] = torch.stack(spreads, -1).amax(-1).mean().item()
            moved[i, j] = (g.var(-1) > 1e-9).float().mean().item()
    return rollout, expected, moved, source.true_graph()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="bcn")
    parser.add_argument("--env-args", default="{}", help="JSON overrides of the env")
    parser.add_argument("--states", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--horizon", type=int, default=20)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rollout, expected, moved, truth = measured(
        args.env, json.loads(args.env_args), args.states, args.repeats, args.horizon, args.gamma, args.seed
    )
    print(
        f"{args.env} {args.env_args}: {args.states} states, {args.repeats} worlds per (state, a_i) in two "
        f"halves, horizon {args.horizon}, gamma {args.gamma}; {platform.machine()}"
    )
    n = len(rollout)
    edge = np.array([[truth.has_edge(i, j) for j in range(n)] for i in range(n)])
    other = ~edge & ~np.eye(n, dtype=bool)
    for label, values in (
        ("rollout xi, E_w Var_aj G", rollout),
        ("critic target, Var_aj E_w G", expected),
        ("share of worlds a_j moved G_i", moved),
    ):
        cells = "; ".join(
            f"{name} {m.min():.2e}..{m.max():.2e} (mean {m.mean():.2e})"
            for name, m in (("edges", values[edge]), ("other pairs", values[other]))
        )
        print(f"{label}: {cells}")


if __name__ == "__main__":
    main()
