"""The ``locfac`` command line.  It parses, dispatches to library functions and turns
bad input into one line on stderr with exit code 2."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from locfacmac.errors import InvalidInput
from partitioning.errors import PartitionError

LATER = {
    "discover": ("discover the dependency graph of an environment (xi matrix, graph, heatmaps)",
                 "the depgraph work"),
    "partition": ("propose, score and rank partitions of the agents from a graph or xi matrix",
                  "the partitioning work"),
    "train": ("train Loc-FACMAC or a baseline (QMIX, LOMAQ, FACMAC, IQL, VDN) over a partition",
              "the learner work"),
    "study": ("run a grid of training runs end to end and write a report with figures",
              "the studies work"),
}  # fmt: skip


class Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        fail(f"{self.prog}: {message}")


def fail(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def parse_env_args(pairs: Sequence[str]) -> dict[str, Any]:
    """``["groups=[[0,1],[2,3]]", "episode_limit=50"]`` -> overrides; values are JSON."""
    overrides: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise InvalidInput(f"--env-arg expects KEY=VALUE, got {pair!r}")
        try:
            overrides[key] = json.loads(text)
        except json.JSONDecodeError as error:
            raise InvalidInput(f"--env-arg {key}: value {text!r} is not valid JSON ({error.msg})") from None
    return overrides


def add_env_options(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    parser.add_argument("--env", required=True, help="environment name (see `locfac envs list`)")
    parser.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE",
                        help="override an environment setting; VALUE is JSON, e.g. groups='[[0,1],[2,3]]' (repeatable)")  # fmt: skip
    if seed:
        parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def build_parser() -> Parser:
    parser = Parser(
        prog="locfac",
        description="locfacmac: discover which robots affect which, partition them, train "
        "Loc-FACMAC and its baselines over each partition, and report the trade-offs.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)

    envs = commands.add_parser("envs", help="list, step, render and tour the environments",
                               description="List, step and render the vectorised environments.")  # fmt: skip
    actions = envs.add_subparsers(dest="envs_command", required=True, metavar="ACTION", parser_class=Parser)
    actions.add_parser("list", help="list the environments with their sizes and settings",
                       description="List the environments, their sizes and their default settings.")  # fmt: skip
    step = actions.add_parser("step", help="step an environment under a random policy and report returns and speed",
                              description="Step B copies of an environment under uniform random actions and print "
                              "episode returns, lengths and env-steps per second.")  # fmt: skip
    add_env_options(step)
    step.add_argument("--num-envs", type=int, default=256, help="copies stepped together (default 256)")
    step.add_argument("--steps", type=int, default=500, help="batched steps (default 500)")
    render = actions.add_parser("render", help="write a GIF of an episode",
                                description="Render one episode (random policy) of an environment to a GIF.")  # fmt: skip
    add_env_options(render)
    render.add_argument("--out", required=True, help="output GIF file")
    render.add_argument("--frames", type=int, default=60, help="at most this many frames (default 60)")
    render.add_argument("--fps", type=float, default=8.0, help="frames per second (default 8)")
    graph = actions.add_parser("graph", help="print an environment's true dependency graph",
                               description="Print the dependency graph an environment is built on, one agent per line.")  # fmt: skip
    add_env_options(graph, seed=False)
    graph.add_argument("--out", help="also draw it to this PNG file")
    tour = actions.add_parser("tour", help="step, render and print the graph of every environment",
                              description="For every environment: sizes, a random-policy baseline, "
                              "the dependency graph and a GIF; writes tour.md into --out.")  # fmt: skip
    tour.add_argument("--out", default="tour", help="output folder (default ./tour)")
    tour.add_argument("--seed", type=int, default=0)

    for name, (summary, arrives) in LATER.items():
        commands.add_parser(name, help=f"{summary} (not available yet)",
                            description=f"{summary[0].upper()}{summary[1:]}.  Not available yet: "
                            f"this command arrives with {arrives}.")  # fmt: skip
    return parser


def run_envs(args: argparse.Namespace) -> None:
    from locfacmac.envs import ENVS, env_config, make_env
    from locfacmac.envs.rollout import render_episode, run_policy
    from locfacmac.envs.tour import describe_graph, draw_graph, tour

    if args.envs_command == "list":
        for name, spec in ENVS.items():
            env = make_env(name)
            settings = ", ".join(f"{k}={v!r}" for k, v in vars(env_config(name)).items())
            print(f"{name}: {spec.summary}\n  agents {env.n_agents}, actions {env.n_actions}, "
                  f"obs_dim {env.obs_dim}, state_dim {env.state_dim}, episode_limit {env.episode_limit}\n"
                  f"  settings: {settings}")  # fmt: skip
            if hasattr(env, "reward_groups"):
                print(f"  reward groups: {[list(g) for g in env.reward_groups]}")
        return
    if args.envs_command == "tour":
        print(tour(args.out, seed=args.seed))
        return
    overrides = parse_env_args(args.env_arg)
    if args.envs_command == "graph":
        env = make_env(args.env, **overrides)
        graph = env.true_graph()
        print(f"{args.env}: {env.n_agents} agents, {graph.number_of_edges()} edges")
        print(describe_graph(graph))
        if args.out:
            draw_graph(
                graph, args.out, f"{args.env}: true dependency graph", getattr(env, "reward_groups", None)
            )
        return
    if args.envs_command == "step":
        env = make_env(
            args.env, num_envs=check_positive("--num-envs", args.num_envs), seed=args.seed, **overrides
        )
        stats = run_policy(env, check_positive("--steps", args.steps))
        print(f"{args.env}: {stats.env_steps} env-steps, {stats.episodes} episodes ended, "
              f"mean return {stats.mean_return:.3f}, mean length {stats.mean_length:.1f}, "
              f"{stats.env_steps_per_s:,.0f} env-steps/s")  # fmt: skip
        return
    if args.envs_command == "render":
        if not args.out.lower().endswith(".gif"):
            raise InvalidInput(f"--out must name a .gif file, got {args.out!r}")
        env = make_env(args.env, num_envs=1, seed=args.seed, **overrides)
        path = render_episode(env, args.out, max_frames=check_positive("--frames", args.frames), fps=args.fps)
        print(f"wrote {path}")


def check_positive(flag: str, value: int) -> int:
    if value <= 0:
        raise InvalidInput(f"{flag} must be positive, got {value}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "envs":
            run_envs(args)
        else:
            fail(f"locfac {args.command}: not available yet; it arrives with {LATER[args.command][1]}")
    except (InvalidInput, PartitionError) as error:
        fail(str(error))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
