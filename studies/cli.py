"""The ``locfac`` command line.  It parses, dispatches to library functions and turns
bad input into one line on stderr with exit code 2."""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import traceback
from collections.abc import Sequence
from typing import Any, NoReturn

from groundwork import stopping
from groundwork.errors import Fault, InvalidInput
from groundwork.files import writable_dir, writable_file
from groundwork.locks import exclusive_folder
from groundwork.settings import parse_pairs, read_yaml_mapping


class Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr and exit code 2."""

    def error(self, message: str) -> NoReturn:
        fail(f"{self.prog}: {message}")


def fail(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def parse_env_args(pairs: Sequence[str]) -> dict[str, Any]:
    """``["groups=[[0,1],[2,3]]", "episode_limit=50"]`` -> overrides; values are JSON."""
    return parse_pairs(pairs, "--env-arg", strings=False)


def add_env_options(parser: argparse.ArgumentParser, seed: bool = True, required: bool = True) -> None:
    parser.add_argument("--env", required=required, help="environment name (see `locfac envs list`)")
    parser.add_argument(
        "--env-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an environment setting; VALUE is JSON, e.g. groups='[[0,1],[2,3]]' (repeatable)",
    )
    if seed:
        parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def build_parser() -> Parser:
    parser = Parser(
        prog="locfac",
        description="locfacmac: discover which robots affect which, partition them, train "
        "Loc-FACMAC and its baselines over each partition, and report the trade-offs.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)

    envs = commands.add_parser(
        "envs",
        help="list, step, render and tour the environments",
        description="List, step and render the vectorised environments.",
    )
    actions = envs.add_subparsers(dest="envs_command", required=True, metavar="ACTION", parser_class=Parser)
    actions.add_parser(
        "list",
        help="list the environments with their sizes and settings",
        description="List the environments, their sizes and their default settings.",
    )
    step = actions.add_parser(
        "step",
        help="step an environment under a random policy and report returns and speed",
        description="Step B copies of an environment under uniform random actions and print "
        "episode returns, lengths and env-steps per second.",
    )
    add_env_options(step)
    step.add_argument("--num-envs", type=int, default=256, help="copies stepped together (default 256)")
    step.add_argument("--steps", type=int, default=500, help="batched steps (default 500)")
    render = actions.add_parser(
        "render",
        help="write a GIF of an episode",
        description="Render one episode (random policy) of an environment to a GIF.",
    )
    add_env_options(render, required=False)
    render.add_argument(
        "--checkpoint",
        help="play this trained policy (final.pt, best.pt or checkpoint.pt) "
        "greedily, in the env it was trained on, instead of random actions",
    )
    render.add_argument("--out", required=True, help="output GIF file")
    render.add_argument("--frames", type=int, default=60, help="at most this many frames (default 60)")
    render.add_argument("--fps", type=float, default=8.0, help="frames per second (default 8)")
    graph = actions.add_parser(
        "graph",
        help="print an environment's true dependency graph",
        description="Print the dependency graph an environment is built on, one agent per line.",
    )
    add_env_options(graph, seed=False)
    graph.add_argument("--out", help="also draw it to this PNG file")
    tour = actions.add_parser(
        "tour",
        help="step, render and print the graph of every environment",
        description="For every environment: sizes, a random-policy baseline, "
        "the dependency graph and a GIF; writes tour.md into --out.",
    )
    tour.add_argument("--out", default="tour", help="output folder (default ./tour)")
    tour.add_argument("--seed", type=int, default=0)
    reference = actions.add_parser(
        "reference",
        help="the mean return of an environment's scripted reference policy, with a 95%% interval",
        description="Run the environment's scripted reference policy (hallway: every group on a step of its "
        "own, the maximum; multi_cartpole: per-cart LQR; bcn: each robot to its landmark) for --episodes "
        "episodes side by side and print its mean global return and 95% interval on the first line, "
        "the random policy's beside it.  Learning results are reported as a fraction of it.",
    )
    add_env_options(reference)
    reference.add_argument("--episodes", type=int, default=512, help="episodes (default 512)")

    add_train_parser(commands)
    discover = commands.add_parser(
        "discover",
        help="discover the dependency graph of an environment (xi matrix, graph, heatmaps)",
        description="Train independent Q-learners and, beside them, a pairwise critic for every ordered "
        "pair of agents; xi_ij = max_{a_i} Var_{a_j} q_i^j measures agent j's influence on agent i "
        "(--mode rollout measures it on the simulator instead). "
        "Writes xi, the thresholded graph in several formats, a heatmap and discovery.json into --out.",
    )
    add_env_options(discover)
    discover.add_argument(
        "--steps",
        type=int,
        help="env steps of training (default 40000; hallway 400000, multi_cartpole 160000: each env's "
        "discover_defaults)",
    )
    discover.add_argument(
        "--num-envs", type=int, help="episodes collected side by side (default 8; hallway 64)"
    )
    discover.add_argument(
        "--mode",
        default="batched",
        choices=["batched", "sequential", "rollout"],
        help="all pair critics in one network (default), one pair at a time as Algorithm 2, "
        "or rollout: the same xi measured on the simulator by counterfactual rollouts, no "
        "critics (--steps and --num-envs do not apply; see --set rollout_states=...)",
    )
    discover.add_argument(
        "--threshold",
        default="otsu",
        help="a number, quantile:Q, topk:K, otsu (default: Otsu on log xi) or gap",
    )
    discover.add_argument("--symmetrise", default="max", help="max (default), mean or min of xi_ij and xi_ji")
    discover.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other discovery setting, e.g. --set batch_size=64 (repeatable)",
    )
    discover.add_argument("--out", required=True, help="output folder")
    discover.add_argument("--quiet", action="store_true", help="no progress bar")
    part = commands.add_parser(
        "partition",
        help="propose, score and rank partitions of the agents from a graph or xi matrix",
        description="Propose partitions of the agents (components, spectral, modularity, agglomerative, "
        "singletons, single), score and rank them, and write partitions.json, one picture per top "
        "candidate and tradeoff.png into --out.",
    )
    source = part.add_mutually_exclusive_group(required=True)
    source.add_argument("--graph", help="a dependency graph file (any format depgraph.load_graph reads)")
    source.add_argument("--xi", help="a xi matrix (.npy or .csv); symmetrised with max")
    source.add_argument("--from", dest="from_dir", help="a `locfac discover` output folder (its xi.npy)")
    part.add_argument("--kappa", type=int, default=1, help="hop radius of the neighbourhoods (default 1)")
    part.add_argument("--k-range", help="numbers of blocks for spectral clustering, e.g. 2-8 or 2,4,6")
    part.add_argument("--methods", help="comma-separated proposers (default: all)")
    part.add_argument("--max-block-size", type=int, help="split blocks larger than this")
    part.add_argument("--top", type=int, default=5, help="draw this many of the best candidates (default 5)")
    part.add_argument("--seed", type=int, default=0)
    part.add_argument("--out", required=True, help="output folder")
    evaluate = commands.add_parser(
        "evaluate",
        help="greedy return of a trained policy with a 95%% confidence interval",
        description="Run a trained policy greedily for --episodes episodes (side by "
        "side) and print the mean global return with a 95% confidence interval.",
    )
    evaluate.add_argument(
        "--checkpoint", required=True, help="final.pt, best.pt or checkpoint.pt of a `locfac train` run"
    )
    evaluate.add_argument("--episodes", type=int, default=100, help="episodes (default 100)")
    evaluate.add_argument(
        "--seed", type=int, default=12345, help="seed of the evaluation episodes (default 12345)"
    )
    evaluate.add_argument("--device", default="cpu", help="cpu (default) or cuda: where the episodes run")

    add_study_parser(commands)
    return parser


def add_study_parser(commands: Any) -> None:
    from studies.presets import preset_names

    study = commands.add_parser(
        "study",
        help="discovery, partitions, a grid of training runs and a report with figures",
        description="Run a study end to end: discover each env's dependency graph, propose partitions, train "
        "every (env, algorithm, partition, kappa, seed) cell and write results.csv, aggregates.csv, "
        "marl_eval.json and report.md with figures into --out.  Re-running the same command continues: "
        "finished cells are skipped and partial ones resume from their checkpoints.",
    )
    source = study.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", help=f"a preset in studies/presets: {', '.join(preset_names())}")
    source.add_argument("--config", help="a study YAML file (fields: see studies/study_config.py)")
    study.add_argument("--out", required=True, help="the study folder")
    study.add_argument("--backend", default="local", help="local (a process pool, the default) or ray")
    study.add_argument("--workers", type=int, help="cells run at once (default: the number of CPUs)")
    study.add_argument("--address", help="with --backend ray: the address of a running Ray cluster to join")
    study.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="replace a study field, e.g. --set steps=100000 --set seeds=[0,1,2], or one field "
        "of a section, e.g. --set partitions.top=1 --set train.num_envs=16 (VALUE is JSON; "
        "repeatable)",
    )
    study.add_argument(
        "--copy-report",
        metavar="DIR",
        help="also copy report.md, the figures it shows and the tables to DIR (no checkpoints)",
    )
    study.add_argument("--quiet", action="store_true", help="no progress bar")


def add_train_parser(commands: Any) -> None:
    train = commands.add_parser(
        "train",
        help="train Loc-FACMAC or a baseline (QMIX, LOMAQ, FACMAC, IQL, VDN) over a partition",
        description="Train an algorithm over a partition of the agents.  Settings come from the "
        "paper's table, then --config, then the options below, then --set.  Writes config.yaml, "
        "metrics.csv, checkpoint.pt, final.pt (the last weights) and best.pt (the best greedy test's) into --out.",
    )
    add_env_options(train, seed=False, required=False)
    train.add_argument(
        "--alg", help="iql, vdn, qmix, lomaq, facmac, locfacmac, ippo, mappo or locppo (default locfacmac)"
    )
    train.add_argument(
        "--partition",
        metavar="SPEC",
        help="single, singletons, groups, true, a JSON file or partitions.json#N "
        "(default: groups where the env has reward groups, else singletons)",
    )
    train.add_argument(
        "--graph",
        metavar="FILE",
        help="dependency graph for the kappa-hop neighbourhoods "
        "(GraphML, GEXF, node-link JSON, edge-list or adjacency CSV, .npy; default: the env's true graph)",
    )
    train.add_argument("--kappa", type=int, help="hop radius of the block neighbourhoods (default 1)")
    train.add_argument("--steps", type=int, help="env steps to train for (default 200000)")
    train.add_argument("--seed", type=int, help="random seed (default 0)")
    train.add_argument("--num-envs", type=int, help="episodes collected side by side per update (default 8)")
    train.add_argument("--out", required=True, help="output folder")
    train.add_argument("--config", metavar="FILE.yaml", help="a YAML mapping of config fields")
    train.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config field, e.g. --set batch_size=32 (VALUE is JSON; repeatable)",
    )
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    train.add_argument("--quiet", action="store_true", help="no progress bar")


def train_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """Config fields from --config, then the explicit options, then --set."""
    overrides: dict[str, Any] = {}
    if args.config:
        overrides.update(read_yaml_mapping(args.config, what="config fields"))
    flags = {
        "env": args.env,
        "alg": args.alg,
        "partition": args.partition,
        "graph": args.graph,
        "kappa": args.kappa,
        "steps": args.steps,
        "seed": args.seed,
        "num_envs": args.num_envs,
    }
    overrides.update({k: v for k, v in flags.items() if v is not None})
    if args.env_arg:
        given = overrides.get("env_args", {})
        if not isinstance(given, dict):
            raise InvalidInput(
                f"--config {args.config}: env_args must be a mapping of env settings, got {given!r}"
            )
        overrides["env_args"] = {**given, **parse_env_args(args.env_arg)}
    overrides.update(parse_pairs(args.set, "--set"))
    if "env" not in overrides:
        raise InvalidInput("locfac train: give --env (or env in --config)")
    return overrides


def run_train(args: argparse.Namespace) -> None:
    from locfacmac.train_config import KAPPA_FALLBACK, kappa_fell_back, resolve_train_config
    from locfacmac.training import train

    overrides = train_overrides(args)
    config = resolve_train_config(overrides)
    if kappa_fell_back(overrides, config):
        print(KAPPA_FALLBACK.format(env=config.env), file=sys.stderr)
    result = train(config, args.out, resume=args.resume, show_progress=not args.quiet)
    print(
        f"{config.alg} on {config.env}: {result.t_env} env steps, {result.updates} updates in "
        f"{result.wall_s:.1f} s; last greedy test return {result.test_return_mean:.4g}; wrote {result.out}"
    )


def run_discover(args: argparse.Namespace) -> None:
    from depgraph.discover_config import discover_config
    from depgraph.discovery import discover
    from depgraph.graph import SYMMETRISE_RULES, Threshold
    from depgraph.report import recovery_line, write_discovery
    from locfacmac.envs import make_env

    overrides = {
        "env": args.env,
        "env_args": parse_env_args(args.env_arg),
        "steps": args.steps,
        "seed": args.seed,
        "num_envs": args.num_envs,
        "mode": args.mode,
        "threshold": args.threshold,
        "symmetrise": args.symmetrise,
        **parse_pairs(args.set, "--set"),
    }
    if args.mode == "rollout" and (args.steps is not None or args.num_envs is not None):
        raise InvalidInput(
            "--steps and --num-envs do not apply to --mode rollout; its budget is "
            "--set rollout_states=N, rollout_repeats=N and rollout_horizon=N (above 12 agents "
            "group_states=N, group_worlds=N and group_copies=N)"
        )
    config = discover_config(overrides)
    Threshold.parse(config.threshold)
    if config.symmetrise not in SYMMETRISE_RULES:
        raise InvalidInput(
            f"--symmetrise must be one of {', '.join(SYMMETRISE_RULES)}, got {config.symmetrise!r}"
        )
    env = make_env(config.env, **config.env_args)
    with exclusive_folder(args.out):
        found = discover(config, show_progress=not args.quiet)
        summary = write_discovery(args.out, config, found, env.true_graph(), groups=env.reward_groups)
    said = "".join(f": {note}" for note in (summary["threshold"].get("note"), summary.get("note")) if note)
    screen = summary["screen"]
    screened = (
        f" ({screen['measured_pairs']:,} pairs measured, {screen['not_measured']:,} left out by a rollout screen)"
        if screen
        else ""
    )
    print(
        f"{config.env}: {len(summary['edges'])} edges at threshold {summary['threshold']['value']:.3g}{said}"
        f"{screened} in {found.wall_s:.1f} s; {recovery_line(summary)}; wrote {args.out}"
    )


def parse_k_range(text: str | None, n_agents: int) -> list[int] | None:
    """The block counts spectral clustering tries: 2 to n_agents - 1 (one block and singletons
    are candidates of their own)."""
    if text is None:
        return None
    try:
        if "-" in text:
            low, high = (int(x) for x in text.split("-", 1))
            values = list(range(low, high + 1))
        else:
            values = [int(x) for x in text.split(",")]
    except ValueError:
        raise InvalidInput(f"--k-range expects LOW-HIGH or a comma list of integers, got {text!r}") from None
    if not values or min(values) < 2 or max(values) >= n_agents:
        raise InvalidInput(
            f"--k-range {text}: spectral clustering splits {n_agents} agents into 2 to {n_agents - 1} blocks"
            if n_agents > 2
            else f"--k-range {text}: {n_agents} agents are too few to split by spectral clustering"
        )
    return values


def run_partition(args: argparse.Namespace) -> None:
    from studies.partition_step import partition_inputs, write_partitions

    affinity, hops = partition_inputs(args.graph, args.xi, args.from_dir)
    methods = [m.strip() for m in args.methods.split(",")] if args.methods else None
    top = check_positive("--top", args.top)
    k_range = parse_k_range(args.k_range, affinity.shape[0])
    if not affinity.any():
        print(
            "warning: the affinity is zero everywhere, so there is no structure to find: every "
            "proposer returns one block or singletons",
            file=sys.stderr,
        )
    with exclusive_folder(args.out):
        candidates = write_partitions(
            affinity,
            hops,
            args.out,
            kappa=args.kappa,
            methods=methods,
            k_range=k_range,
            max_block_size=args.max_block_size,
            seed=args.seed,
            top=top,
        )
    best = candidates[0]
    print(
        f"{len(candidates)} candidates; best: {[list(b) for b in best.partition.blocks]} "
        f"(silhouette {best.scores['silhouette']:.3f}, mixer cost {best.scores['mixer_cost']}, "
        f"by {', '.join(best.methods)}); wrote {args.out}"
    )


def run_study_command(args: argparse.Namespace) -> int:
    from studies.pipeline import run_study
    from studies.study_config import load_study

    study = load_study(args.preset, args.config, parse_pairs(args.set, "--set"))
    if args.address and args.backend != "ray":
        raise InvalidInput("--address joins a Ray cluster; it needs --backend ray")
    if args.copy_report:
        writable_dir(args.copy_report, "--copy-report")
    summary = run_study(
        study,
        args.out,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        show_progress=not args.quiet,
    )
    print(summary.describe())
    if args.copy_report:
        from pathlib import Path

        from studies.report import copy_report

        print(f"copied the report to {copy_report(Path(args.out), Path(args.copy_report))}")
    if summary.failed:
        print(
            f"{summary.failed} of {summary.cells} cells failed (their errors are in the report); the same "
            "command again re-runs them",
            file=sys.stderr,
        )
        return 1
    return 0


def run_evaluate(args: argparse.Namespace) -> None:
    from locfacmac.evaluation import evaluate

    episodes = check_positive("--episodes", args.episodes)
    print(evaluate(args.checkpoint, episodes, seed=args.seed, device=args.device).describe())


def run_envs(args: argparse.Namespace) -> None:
    from locfacmac.envs import ENVS, env_config, make_env
    from locfacmac.envs.external import external_envs_text
    from locfacmac.envs.rollout import render_episode, run_policy
    from locfacmac.envs.tour import describe_graph, draw_graph, tour
    from locfacmac.partition_spec import known_graph

    if args.envs_command == "list":
        for name, spec in ENVS.items():
            env = make_env(name)
            settings = ", ".join(f"{k}={v!r}" for k, v in vars(env_config(name)).items())
            print(
                f"{name}: {spec.summary}\n  agents {env.n_agents}, actions {env.action_text()}, "
                f"obs_dim {env.obs_dim}, state_dim {env.state_dim}, episode_limit {env.episode_limit}\n"
                f"  settings: {settings}"
            )
            if env.reward_groups is not None:
                print(f"  reward groups: {[list(g) for g in env.reward_groups]}")
        print(external_envs_text())
        return
    if args.envs_command == "tour":
        writable_dir(args.out, "--out")
        print(tour(args.out, seed=args.seed))
        return
    if args.envs_command == "render" and args.checkpoint:
        render_checkpoint(args)
        return
    if args.env is None:
        raise InvalidInput(f"locfac envs {args.envs_command}: give --env")
    overrides = parse_env_args(args.env_arg)
    if args.envs_command == "reference":
        from locfacmac.envs.reference import random_return, reference_return

        episodes = check_positive("--episodes", args.episodes)
        found = reference_return(args.env, overrides, episodes=episodes, seed=args.seed)
        if found is None:
            raise InvalidInput(f"{args.env} has no reference policy")
        random = random_return(args.env, overrides, episodes=episodes, seed=args.seed)
        print(
            f"{found.mean:.6g} (95% CI {found.low:.6g} to {found.high:.6g}) over {episodes} episodes: the "
            f"{args.env} reference policy; the random policy scores {random.describe()}"
        )
        return
    if args.envs_command == "graph":
        env = make_env(args.env, **overrides)
        if args.out:
            writable_file(args.out, "--out")
        graph = known_graph(env)()
        print(f"{args.env}: {env.n_agents} agents, {graph.number_of_edges()} edges")
        print(describe_graph(graph))
        if args.out:
            draw_graph(graph, args.out, f"{args.env}: true dependency graph", env.reward_groups)
        return
    if args.envs_command == "step":
        env = make_env(
            args.env, num_envs=check_positive("--num-envs", args.num_envs), seed=args.seed, **overrides
        )
        stats = run_policy(env, check_positive("--steps", args.steps))
        print(
            f"{args.env}: {stats.env_steps} env-steps, {stats.episodes} episodes ended, "
            f"mean return {stats.mean_return:.3f}, mean length {stats.mean_length:.1f}, "
            f"{stats.env_steps_per_s:,.0f} env-steps/s"
        )
        return
    if args.envs_command == "render":
        frames = check_render_args(args)
        env = make_env(args.env, num_envs=1, seed=args.seed, **overrides)
        print(f"wrote {render_episode(env, args.out, max_frames=frames, fps=args.fps)}")


def render_checkpoint(args: argparse.Namespace) -> None:
    from locfacmac.envs.rollout import render_episode
    from locfacmac.evaluation import greedy_policy, load_policy

    frames = check_render_args(args)
    if args.env is not None or args.env_arg:
        raise InvalidInput("--checkpoint renders the env the policy was trained on; drop --env/--env-arg")
    policy = load_policy(args.checkpoint)
    env = policy.make_env(1, args.seed, autoreset_mode="next_step")
    print(
        f"wrote {render_episode(env, args.out, max_frames=frames, policy=greedy_policy(policy), fps=args.fps)}"
    )


def check_render_args(args: argparse.Namespace) -> int:
    """``envs render``'s --out, --frames and --fps, checked before any frame is drawn; the frames."""
    if not args.out.lower().endswith(".gif"):
        raise InvalidInput(f"--out must name a .gif file, got {args.out!r}")
    if not (math.isfinite(args.fps) and args.fps > 0):
        raise InvalidInput(f"--fps must be a positive number, got {args.fps}")
    frames = check_positive("--frames", args.frames)
    writable_file(args.out, "--out")
    return frames


def check_positive(flag: str, value: int) -> int:
    if value <= 0:
        raise InvalidInput(f"{flag} must be positive, got {value}")
    return value


INTERRUPT_HINTS = {
    "train": "the same command with --resume continues from the last checkpoint in --out (or starts over)",
    "study": "the same command again skips the finished cells and resumes the others",
}


def stopped_line(command: str, stop: stopping.Stopped) -> str:
    """One line for a command that a signal stopped: what was saved and how to go on."""
    what = "interrupted" if stop.name == "SIGINT" else f"stopped by {stop.name}"
    if command == "train" and stop.saved:
        return f"{what}: wrote {stop.saved}; the same command with --resume continues from it"
    return f"{what}: {INTERRUPT_HINTS.get(command, 'nothing more was written')}"


def fault_lines(command: str, fault: Fault, argv: Sequence[str]) -> None:
    """The user's own traceback where their code raised, then one line: what happened,
    what is complete, and for a run, the command that continues it."""
    if fault.cause_traceback and fault.__cause__ is not None:
        traceback.print_exception(fault.__cause__, file=sys.stderr)
    hint = ""
    if command == "train":
        again = [*argv, *([] if "--resume" in argv else ["--resume"])]
        hint = f"; then continue with: {shlex.join(['locfac', *again])}"
    print(f"error: {fault}{hint}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    # Our own handlers for SIGINT and SIGTERM: a run stops at its next safe point with a
    # checkpoint written.  Setting them also covers a process started in the background
    # of a non-interactive shell, which inherits SIGINT ignored (a lost Ctrl-C).
    stopping.install()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    commands = {
        "envs": run_envs,
        "train": run_train,
        "discover": run_discover,
        "partition": run_partition,
        "evaluate": run_evaluate,
        "study": run_study_command,
    }
    try:
        code = commands[args.command](args) or 0
        sys.stdout.flush()  # inside the try: a closed pipe shows up here, not at exit
    except InvalidInput as error:
        fail(str(error))
    except Fault as error:
        fault_lines(args.command, error, argv)
        return 1
    except stopping.Stopped as stop:
        print(stopped_line(args.command, stop), file=sys.stderr)
        return stop.exit_code
    except KeyboardInterrupt:
        print(
            f"interrupted: {INTERRUPT_HINTS.get(args.command, 'nothing more was written')}", file=sys.stderr
        )
        return 130  # 128 + SIGINT, as shells report it
    except BrokenPipeError:
        # The reader went away (`locfac envs list | head`): stop quietly, as Unix tools
        # do, and keep the interpreter from reporting the same error at its own flush.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except MemoryError:
        fail(
            f"locfac {args.command}: not enough memory for what was asked (fewer copies, episodes or steps?)"
        )
    except RuntimeError as error:
        if "can't allocate memory" not in str(error):
            raise
        # torch's allocator raises RuntimeError, not MemoryError
        fail(
            f"locfac {args.command}: not enough memory for what was asked (fewer copies, episodes or steps?)"
        )
    except OSError as error:
        if error.filename is None:
            raise
        # trouble with a file the command reads or writes (a disk that filled up, a folder
        # made read-only while it ran): the path and the reason, not a traceback
        fail(f"{error.filename}: {error.strerror}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
