"""A tour of the environments: sizes, a random-policy baseline, the dependency graph and a GIF each.

This is the toolkit's first end-to-end job: ``locfac envs tour --out DIR``.
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx

from groundwork.files import atomic_path, write_text
from locfacmac.envs.drawing import colour, new_figure
from locfacmac.envs.reference import reference_return
from locfacmac.envs.registry import ENVS, make_env
from locfacmac.envs.rollout import render_episode, run_policy


def describe_graph(graph: nx.Graph) -> str:
    """One line per agent: ``agent: neighbours``."""
    return "\n".join(
        f"  {node:>3}: {' '.join(str(n) for n in sorted(graph[node])) or '-'}" for node in sorted(graph)
    )


def draw_graph(graph: nx.Graph, path: str | Path, title: str, groups=None) -> Path:
    """Draw ``graph`` to a PNG; nodes coloured by ``groups`` (a list of agent lists) if given."""
    fig = new_figure(4.5, 4.0, dpi=100)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.88))
    group_of = {a: g for g, members in enumerate(groups or []) for a in members}
    layout = nx.spring_layout(graph, seed=0) if graph.number_of_edges() else nx.circular_layout(graph)
    colours = [colour(group_of.get(node, 0)) for node in graph]
    nx.draw_networkx(graph, layout, ax=ax, node_color=colours, font_color="white", node_size=380)
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)


def tour(
    out: str | Path, *, num_envs: int = 1024, steps: int = 600, seed: int = 0, show_progress: bool = True
) -> str:
    """Step, render and print the dependency graph of every environment; returns the text report.

    Writes ``ENV.gif`` and ``ENV_graph.png`` for each environment and ``tour.md`` into ``out``.
    """
    out = Path(out)
    lines = ["# locfacmac environment tour", ""]
    for name, spec in ENVS.items():
        env = make_env(name, num_envs=num_envs, seed=seed)
        stats = run_policy(env, steps)
        graph = env.true_graph()
        groups = env.reward_groups
        gif = render_episode(
            make_env(name, num_envs=1, seed=seed), out / f"{name}.gif", show_progress=show_progress
        )
        png = draw_graph(graph, out / f"{name}_graph.png", f"{name}: true dependency graph", groups)
        lines += [
            f"## {name}: {spec.summary}",
            "",
            f"- agents {env.n_agents}, actions {env.action_text()}, obs_dim {env.obs_dim}, "
            f"state_dim {env.state_dim}, episode_limit {env.episode_limit}",
            f"- random policy over {stats.episodes} episodes ({num_envs} copies): mean return "
            f"{stats.mean_return:.2f}, mean length {stats.mean_length:.1f}, "
            f"{stats.env_steps_per_s:,.0f} env-steps/s",
            f"- reference policy (`locfac envs reference`): mean return {reference_return(name).describe()}",
            f"- dependency graph: {graph.number_of_edges()} edges"
            + (f"; reward groups {[list(g) for g in groups]}" if groups else ""),
            "",
            "```",
            describe_graph(graph),
            "```",
            "",
            f"![{name}]({gif.name}) ![{name} graph]({png.name})",
            "",
        ]
    report = "\n".join(lines)
    write_text(out / "tour.md", report)
    return report
