"""What a hallway policy does with its episodes: the learning issue's greedy collapse, looked at.

    python -m benchmarks.hallway_greedy RUN/best.pt RUN/final.pt --episodes 256

For each checkpoint, greedy play and the behaviour policy's exploration (its
``epsilon_finish``, drawn per block where it explored per block) on the same ``--episodes``
starts: the mean return, how many groups per episode scored, failed (a member at the goal
alone) or never finished, the steps per episode on which the hold-back rule stopped a
group that had arrived whole, the episodes in which some group was held on ``--stuck``
steps in a row (two deterministic groups that keep arriving together), the episodes in
which two groups first arrived whole on the same step, the median step of a group's first
whole arrival, and the actor's
margin between its best and second-best logit on the steps of agents still playing.
"""

from __future__ import annotations

import argparse
import sys

import torch

from locfacmac.acting import AgentActor
from locfacmac.envs.hallway import ACTIVE, FAILED, SCORED, Hallway
from locfacmac.evaluation import TrainedPolicy, load_policy
from partitioning.partition import Partition


def play(policy: TrainedPolicy, episodes: int, seed: int, epsilon: float, stuck: int) -> dict[str, float]:
    env = policy.make_env(episodes, seed)
    block_of = None
    if policy.config.exploration == "block":
        block_of = torch.tensor(Partition(policy.task.blocks, env.n_agents).block_of())
    actor = AgentActor(policy.actor.net, policy.actor.inputs, block_of=block_of)
    logits: list[torch.Tensor] = []
    hook = actor.net.register_forward_hook(lambda _m, _i, out: logits.append(out[0].detach()))
    generator = torch.Generator().manual_seed(seed)
    obs, _ = env.reset()
    actor.reset(episodes)
    held = torch.zeros(episodes, len(env.reward_groups))
    run = torch.zeros_like(held)  # consecutive held steps, per group
    longest = torch.zeros_like(held)
    returns = torch.zeros(episodes)
    margins: list[torch.Tensor] = []
    running = torch.ones(episodes, dtype=torch.bool)
    first = torch.full_like(held, -1.0)  # the step a group first arrived whole (held or scored)
    for t in range(env.episode_limit):
        active = env.agent_active.bool() & running[:, None]
        actions = actor(obs, epsilon, generator)
        top = logits[-1].topk(2, -1).values
        margins.append((top[..., 0] - top[..., 1])[active])
        obs, _, rewards, term, trunc, _ = env.step(actions)
        returns += rewards.sum(-1) * running
        step_held = env.last_held.float()
        whole = env.last_held | (env.group_status == SCORED)
        first = torch.where((first < 0) & whole, torch.full_like(first, float(t)), first)
        held += step_held
        run = (run + 1) * step_held
        longest = torch.maximum(longest, run)
        running &= ~(term | trunc)
        if not bool(running.any()):
            break
    hook.remove()
    status = env.group_status
    margin = torch.cat(margins)
    # two groups whose first whole arrival fell on the same step
    same = (first[:, :, None] == first[:, None, :]) & (first[:, :, None] >= 0)
    same = (same & ~torch.eye(first.shape[1], dtype=torch.bool)).flatten(1).any(-1)
    return {
        "return": float(returns.mean()),
        "scored": float((status == SCORED).sum(-1).float().mean()),
        "failed": float((status == FAILED).sum(-1).float().mean()),
        "unfinished": float((status == ACTIVE).sum(-1).float().mean()),
        "held_steps": float(held.sum(-1).mean()),
        "any_held": float((held.sum(-1) > 0).float().mean()),
        "stuck": float((longest.max(-1).values >= stuck).float().mean()),
        "same_step": float(same.float().mean()),
        "arrival_median": float(first[first >= 0].median()) if bool((first >= 0).any()) else float("nan"),
        "margin_median": float(margin.median()),
        "margin_below_0.1": float((margin < 0.1).float().mean()),
    }


COLUMNS = (
    ("return", "return"),
    ("scored", "scored"),
    ("failed", "failed"),
    ("unfinished", "unfinished"),
    ("held_steps", "held steps"),
    ("any_held", "episodes held"),
    ("stuck", "episodes stuck"),
    ("same_step", "episodes with two groups arriving on one step"),
    ("arrival_median", "first arrival step (median)"),
    ("margin_median", "logit margin (median)"),
    ("margin_below_0.1", "margins < 0.1"),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="+", help="best.pt, final.pt or checkpoint.pt of hallway runs")
    parser.add_argument("--episodes", type=int, default=256)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--stuck", type=int, default=10, help="held steps in a row that count as stuck")
    args = parser.parse_args(argv)
    print("| checkpoint | play | " + " | ".join(title for _, title in COLUMNS) + " |")
    print("|---|---|" + "---:|" * len(COLUMNS))
    policies = {path: load_policy(path) for path in args.checkpoints}
    for path, policy in policies.items():
        if policy.config.env != Hallway.name:
            print(
                f"hallway_greedy: {path} was trained on {policy.config.env!r}, not the hallway",
                file=sys.stderr,
            )
            return 2
    for path, policy in policies.items():
        finish = policy.config.epsilon_finish
        for name, epsilon in (("greedy", 0.0), (f"epsilon {finish:g}", finish)):
            row = play(policy, args.episodes, args.seed, epsilon, args.stuck)
            cells = " | ".join(f"{row[key]:.3g}" for key, _ in COLUMNS)
            print(f"| {path} | {name} | {cells} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
