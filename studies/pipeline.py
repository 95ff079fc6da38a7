"""``run_study``: env -> discovery -> partitions -> every cell trained -> results and report.

Layout of a study directory::

    study.yaml                     the resolved study config
    <env>/discovery/               a `locfac discover` output (xi, graph, heatmap, discovery.json)
    <env>/partitions/              a `locfac partition` output (partitions.json, figures)
    <env>/<alg>/<partition>/kappa<k>/seed<s>/   one `locfac train` run + result.json
    results.csv, aggregates.csv, marl_eval.json, report.md, figures/

Re-running the same command continues: finished steps and cells are skipped, partial
cells resume from their checkpoints.  A different study config in the same directory is
refused rather than mixed in.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from groundwork import stopping
from groundwork.errors import InvalidInput
from groundwork.files import write_text
from groundwork.locks import LOCK, exclusive_folder
from groundwork.progress import progress_bar
from groundwork.tables import Value, read_rows
from locfacmac.envs import make_env
from partitioning import Partition
from partitioning.partitions_file import FILE, read_partitions
from studies.backends import BACKENDS, default_workers, require_ray, run_local, run_ray
from studies.cell_run import is_done, read_result
from studies.cells import Cell, env_cells
from studies.study_config import EnvEntry, StudyConfig, study_from_mapping


@dataclass(frozen=True)
class StudySummary:
    out: Path
    cells: int
    done: int
    failed: int
    skipped: int  # finished before this invocation
    report: Path | None

    def describe(self) -> str:
        report = f"; report {self.report}" if self.report else ""
        return (
            f"{self.cells} cells: {self.done} done ({self.skipped} of them finished earlier and skipped), "
            f"{self.failed} failed{report}"
        )


def prepare_study_dir(study: StudyConfig, out: Path) -> None:
    """Create ``out`` with ``study.yaml``, or check an existing one holds the same study."""
    saved = out / "study.yaml"
    text = yaml.safe_dump(study.to_dict(), sort_keys=False)
    if saved.is_file():
        before = study_from_mapping(yaml.safe_load(saved.read_text()), str(saved))
        if before != study:
            raise InvalidInput(
                f"{out} holds a different study (see {saved}); choose another --out to run this one"
            )
        return
    if out.is_dir() and any(p.name != LOCK for p in out.iterdir()):
        raise InvalidInput(f"--out {out} is not empty and holds no study.yaml; choose another --out")
    write_text(saved, text)


def discovery_step(study: StudyConfig, entry: EnvEntry, out: Path, show_progress: bool) -> Path:
    """``<env>/discovery``, run unless it is already complete."""
    from depgraph.discovery import discover
    from depgraph.report import write_discovery

    where = out / entry.key / "discovery"
    if (where / "discovery.json").is_file():
        return where
    config = study.discovery.config_for(entry)
    env = make_env(entry.name, **entry.args)
    found = discover(config, show_progress=show_progress)
    write_discovery(where, config, found, env.true_graph(), groups=env.reward_groups)
    return where


def partition_step(study: StudyConfig, entry: EnvEntry, discovered: Path, out: Path) -> list[Partition]:
    """The discovered candidate partitions, best first (``<env>/partitions``)."""
    from studies.partition_step import partition_inputs, write_partitions

    where = out / entry.key / "partitions"
    if not (where / FILE).is_file():
        affinity, hops = partition_inputs(from_dir=str(discovered))
        p = study.partitions
        write_partitions(
            affinity,
            hops,
            where,
            kappa=study.kappas[0],
            methods=p.methods,
            max_block_size=p.max_block_size,
            top=max(p.top, 1),
        )
    return read_partitions(where / FILE)


def plan_cells(study: StudyConfig, out: Path, show_progress: bool = True) -> list[Cell]:
    """Discovery and partitions for every env (as needed), then the whole grid of cells."""
    from depgraph.exports import load_graph

    cells = []
    for entry in study.envs:
        env = make_env(entry.name, **entry.args)
        candidates, graph = [], None
        if study.discovery.enabled:
            discovered = discovery_step(study, entry, out, show_progress)
            candidates = partition_step(study, entry, discovered, out)
            if study.partitions.graph == "discovered":
                graph = load_graph(discovered / "graph.graphml", env.n_agents)
        cells += env_cells(study, entry, env, candidates, graph)
    return cells


def last_metrics(cell_dir: Path) -> dict[str, Value] | None:
    """The last row of a cell's metrics.csv (None before its first row)."""
    rows = read_rows(cell_dir / "metrics.csv")
    return rows[-1] if rows else None


def rerun_lines(out: Path, pending: list[Cell]) -> list[str]:
    """What a re-run does with each cell an earlier run had begun: resume it from its
    checkpoint, start it over, or run again one that failed."""
    from locfacmac.checkpoint import load_checkpoint

    lines = []
    for cell in pending:
        where = out / cell.path
        earlier = read_result(where)
        if earlier is not None and earlier.get("status") == "failed":
            lines.append(f"re-running {cell.path}, which failed: {earlier.get('error', 'no error recorded')}")
        elif (where / "checkpoint.pt").is_file():
            t_env = load_checkpoint(where / "checkpoint.pt")["progress"]["t_env"]
            lines.append(f"resuming {cell.path} from its checkpoint at t_env {t_env:,}")
        elif where.is_dir() and any(where.iterdir()):
            lines.append(f"starting {cell.path} over: it was stopped before its first checkpoint")
    return lines


def run_study(
    study: StudyConfig,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    show_progress: bool = True,
) -> StudySummary:
    """Run (or continue) ``study`` in ``out`` and write its results and report; ``out``
    is this process's alone meanwhile (each cell's folder is its training run's)."""
    if backend not in BACKENDS:
        raise InvalidInput(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if workers is not None and workers <= 0:
        raise InvalidInput(f"--workers must be positive, got {workers}")
    if backend == "ray":
        require_ray()  # before discovery runs, not after
    out = Path(out)
    with exclusive_folder(out):
        return study_in(study, out, backend, workers, address, show_progress)


def study_in(
    study: StudyConfig, out: Path, backend: str, workers: int | None, address: str | None, show_progress: bool
) -> StudySummary:
    from studies.report import write_report
    from studies.results import collect_results, fmt, write_results

    prepare_study_dir(study, out)
    cells = plan_cells(study, out, show_progress)
    write_text(out / "cells.csv", cells_table(cells))
    repeats = [c for c in cells if c.same_as is not None]
    pending = [c for c in cells if c.same_as is None and not is_done(out / c.path)]
    skipped = len(cells) - len(repeats) - len(pending)
    for c in repeats:
        print(f"{c.path} trains what {c.same_as} trains: it shares that cell's run", flush=True)
    for line in rerun_lines(out, pending):
        print(line, flush=True)
    failed = 0
    bar = progress_bar(
        sum(c.config.steps for c in pending), f"study {study.name}", show_progress, unit="step"
    )
    finished: set[str] = set()

    def tick() -> None:
        steps, latest = 0, None
        for cell in pending:
            row = last_metrics(out / cell.path)
            if row is not None:
                steps += min(int(row["t_env"]), cell.config.steps)
                if cell.path not in finished:
                    latest = (cell, row)
        bar.update(max(steps - bar.n, 0))
        shown = {"cells": f"{len(finished)}/{len(pending)}", "failed": failed}
        if latest is not None:
            shown["running"] = (
                f"{latest[0].variant} seed {latest[0].seed} test {fmt(latest[1]['test_return_mean'])}"
            )
        bar.set_postfix(**shown)

    ev = study.evaluation
    n = workers or default_workers()
    if backend == "local":
        stream = run_local(out, pending, episodes=ev.episodes, eval_seed=ev.seed, workers=n, on_tick=tick)
    else:
        stream = run_ray(
            out, pending, episodes=ev.episodes, eval_seed=ev.seed, workers=n, address=address, on_tick=tick
        )
    # A signal waits for the backend's next poll (raised inside Ray's C code it would be
    # lost as a SystemError); the backend then stops its cells, which checkpoint.
    with stopping.safe_points():
        try:
            for cell, result in stream:
                finished.add(cell.path)
                if result["status"] != "done":
                    failed += 1
                    print(f"cell {cell.path} failed: {result['error']}", flush=True)
                tick()
        finally:
            stream.close()  # a stop raised out here ends the backend's cells now, not at collection
            bar.close()
    results = collect_results(out, cells)
    table = write_results(out, cells, results)
    report = write_report(out, study, cells, results, table)
    done = sum(r["status"] == "done" for r in results)
    return StudySummary(out, len(cells), done, len(cells) - done, skipped, report)


def cells_table(cells: list[Cell]) -> str:
    from io import StringIO

    buffer = StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["path", "env", "alg", "partition", "kappa", "setting", "seed", "steps", "blocks", "same_as"]
    )
    for c in cells:
        writer.writerow(
            [
                c.path,
                c.env,
                c.alg,
                c.partition,
                c.kappa,
                c.setting,
                c.seed,
                c.config.steps,
                json.dumps([list(b) for b in c.blocks]),
                c.same_as or "",
            ]
        )
    return buffer.getvalue()
