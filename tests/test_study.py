"""`locfac study` end to end on a tiny hallway study: outputs, resume after a kill, a failing
cell, and the Ray backend against the local one."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import networkx as nx
import pytest
import yaml

from locfacmac.evaluation import evaluate
from studies.cli import main
from studies.pipeline import run_study
from studies.results import TIMING
from studies.study_config import study_from_mapping

TINY = {
    "name": "tiny",
    "envs": [
        {
            "name": "hallway",
            "label": "h22",
            "args": {"groups": [[0, 1], [2, 3]], "chain_length": 2, "episode_limit": 20},
        }
    ],
    "discovery": {"steps": 400, "num_envs": 4},
    "partitions": {"top": 1, "fixed": []},  # 400 discovery steps find noise: any partition will do
    "algorithms": ["locfacmac", "qmix"],
    "seeds": [0],
    "steps": 800,
    "train": {
        "num_envs": 4,
        "batch_size": 8,
        "log_interval": 200,
        "test_episodes": 4,
        "checkpoint_interval": 200,
        "epsilon_anneal_steps": 400,
    },
    "evaluation": {"episodes": 8},
}


def rows_without_timing(path: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(path.open())]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    summary = run_study(study_from_mapping(TINY), out, workers=2, show_progress=False)
    return out, summary


def test_each_cell_reevaluates_its_best_weights_on_ten_times_the_episodes_as_the_headline(finished):
    out, _ = finished
    seed = study_from_mapping(TINY).evaluation.seed
    found = []
    for path in sorted(out.rglob("result.json")):
        result = json.loads(path.read_text())
        absolute = evaluate(path.parent / "best.pt", 80, seed=seed)
        assert result["absolute_of"] == "best.pt" and len(result["absolute_returns"]) == 80
        assert result["absolute_return"] == absolute.mean
        assert result["final_return"] == evaluate(path.parent / "final.pt", 8, seed=seed).mean
        found.append(result["absolute_return"])
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert len(found) == 2 and sorted(float(r["absolute_return"]) for r in rows) == pytest.approx(
        sorted(found)
    )
    compared = list(csv.DictReader((out / "comparisons.csv").open()))
    by_variant = {r["variant"]: float(r["absolute_return"]) for r in rows}  # one seed each
    assert float(compared[0]["mean"]) == pytest.approx(by_variant[compared[0]["variant"]])
    assert float(compared[0]["baseline_mean"]) == pytest.approx(by_variant[compared[0]["baseline"]])


def test_a_tiny_study_writes_results_and_a_report_whose_images_exist(finished):
    out, summary = finished
    assert (summary.cells, summary.done, summary.failed) == (2, 2, 0)
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert sorted((r["alg"], r["partition"]) for r in rows) == [("locfacmac", "top0"), ("qmix", "single")]
    assert all(r["status"] == "done" and float(r["final_return"]) >= 0 for r in rows)
    assert [r["mixer_cost"] for r in rows if r["alg"] == "qmix"] == ["4"]  # one block: N_kappa is everyone
    report = (out / "report.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(images) >= 5
    for image in images:
        assert (out / image).is_file(), image
    page = (out / "report.html").read_text()  # self-contained: every image inlined
    assert page.count("<img") == len(images) and page.count("data:image/png;base64,") == len(images)
    assert "Loc-FACMAC against the baselines" in report
    compared = list(csv.DictReader((out / "comparisons.csv").open()))
    assert [(c["variant"], c["baseline"]) for c in compared] == [("locfacmac[top0]", "qmix")]
    # one seed a side: no probability of improvement, no intervals, and the report says so
    assert compared[0]["probability_of_improvement"] == ""
    assert "| qmix |" in report and "– (one seed on a side) |" in report
    assert "one seed: no interval" in report and "one seed, no interval" in report
    for name in ("aggregates.csv", "comparisons.csv", "marl_eval.json", "cells.csv", "study.yaml"):
        assert (out / name).is_file()
    # neither FACMAC nor LOMAQ ran, and Loc-FACMAC has one block count: no claim can be checked
    assert (out / "claims.csv").read_text().splitlines() == ["env,claim,holds,evidence"]


def test_marl_eval_export_has_the_raw_data_layout(finished):
    import json

    out, _ = finished
    data = json.loads((out / "marl_eval.json").read_text())
    run = data["hallway"]["h22"]["qmix"]["seed_0"]
    steps = [k for k in run if k.startswith("step_")]
    assert len(steps) >= 4 and all(set(run[k]) == {"step_count", "return"} for k in steps)
    assert len(run["absolute_metrics"]["return"]) == 10 * TINY["evaluation"]["episodes"]


def test_rerunning_a_finished_study_skips_every_cell(finished):
    out, _ = finished
    before = {p: p.stat().st_mtime_ns for p in out.rglob("result.json")}
    summary = run_study(study_from_mapping(TINY), out, workers=2, show_progress=False)
    assert (summary.skipped, summary.done) == (2, 2)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("result.json")} == before


def test_a_study_killed_after_its_first_cell_resumes_and_ends_as_an_uninterrupted_one(finished, tmp_path):
    out = tmp_path / "killed"
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "studies.cli",
            "study",
            "--config",
            str(config),
            "--out",
            str(out),
            "--workers",
            "1",
            "--quiet",
        ],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(list(out.rglob("result.json"))) < 1:
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    first = list(out.rglob("result.json"))
    assert len(first) == 1, "the first cell did not finish in time"
    stamp = first[0].stat().st_mtime_ns
    summary = run_study(study_from_mapping(TINY), out, workers=1, show_progress=False)
    assert (summary.skipped, summary.done) == (1, 2)
    assert first[0].stat().st_mtime_ns == stamp  # the finished cell was not run again
    assert rows_without_timing(out / "results.csv") == rows_without_timing(finished[0] / "results.csv")


def test_killing_the_study_process_alone_ends_its_workers(tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                **TINY,
                "steps": 100_000,
                "discovery": {"enabled": False},
                "partitions": {"top": 0, "fixed": ["groups"]},
            }
        )
    )
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "studies.cli",
            "study",
            "--config",
            str(config),
            "--out",
            str(tmp_path / "out"),
            "--workers",
            "2",
            "--quiet",
        ],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=(tmp_path / "stderr.txt").open("w"),
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(tmp_path.rglob("metrics.csv"))) < 2:
        time.sleep(0.2)
    assert len(list(tmp_path.rglob("metrics.csv"))) == 2, "the cells did not start in time"
    process.kill()  # the study process only, not its process group
    process.wait()
    deadline = time.monotonic() + 30
    alive = True
    while alive and time.monotonic() < deadline:
        try:
            os.killpg(process.pid, 0)  # anything left of the group: workers, the resource tracker
            time.sleep(0.2)
        except ProcessLookupError:
            alive = False
    if alive:
        os.killpg(process.pid, signal.SIGKILL)
    assert not alive, "workers outlived the study process"
    # nothing of the study is left to complain, e.g. a resource tracker about leaked semaphores
    assert (tmp_path / "stderr.txt").read_text() == ""


def test_a_rerun_says_what_it_does_with_each_cell_an_earlier_run_began(finished, tmp_path):
    import json
    import shutil

    from studies.pipeline import plan_cells, rerun_lines

    out, _ = finished
    cells = sorted(plan_cells(study_from_mapping(TINY), out, show_progress=False), key=lambda c: c.alg)
    saved, failed = (tmp_path / c.path for c in cells)  # locfacmac, qmix
    saved.mkdir(parents=True)
    shutil.copy(out / cells[0].path / "checkpoint.pt", saved)
    failed.mkdir(parents=True)
    (failed / "result.json").write_text(json.dumps({"status": "failed", "error": "TrainingDiverged: boom"}))
    lines = rerun_lines(tmp_path, cells)
    assert lines[0].startswith(f"resuming {cells[0].path} from its checkpoint at t_env ")
    assert lines[1] == f"re-running {cells[1].path}, which failed: TrainingDiverged: boom"
    (failed / "result.json").unlink()
    (failed / "metrics.csv").write_text("t_env\n")
    assert (
        rerun_lines(tmp_path, cells)[1]
        == f"starting {cells[1].path} over: it was stopped before its first checkpoint"
    )


def test_a_failing_cell_is_recorded_and_the_others_finish(tmp_path):
    study = dict(TINY, train={**TINY["train"], "actor_lr": 1e30})  # the actor-critic cell diverges
    summary = run_study(study_from_mapping(study), tmp_path, workers=2, show_progress=False)
    rows = {r["alg"]: r for r in csv.DictReader((tmp_path / "results.csv").open())}
    assert (summary.done, summary.failed) == (1, 1)
    assert rows["qmix"]["status"] == "done"
    assert rows["locfacmac"]["status"] == "failed"
    assert rows["locfacmac"]["error"].startswith("TrainingDiverged: training diverged at t_env")
    assert "## Failed cells" in (tmp_path / "report.md").read_text()


def test_the_ray_backend_gives_the_local_backends_results(finished, tmp_path):
    pytest.importorskip("ray")
    run_study(study_from_mapping(TINY), tmp_path, backend="ray", workers=2, show_progress=False)
    assert rows_without_timing(tmp_path / "results.csv") == rows_without_timing(finished[0] / "results.csv")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"algorithms": ["nope"]}, "unknown algorithm 'nope'"),
        ({"seeds": [0, 0]}, "study: seeds must be distinct"),
        ({"train": {"env": "bcn"}}, "study: train.env is set per cell by the study"),
        ({"train": {"bogus": 1}}, "study: unknown train setting 'bogus'"),
        ({"partitions": {"fixed": ["all"]}}, "fixed reference 'all' is not one of"),
        ({"envs": [{"name": "maze"}]}, "study: unknown environment 'maze'; built in are hallway"),
        ({"colour": "red"}, "unknown setting 'colour'"),
        ({"train": {"critic_lr": -1}}, "train: critic_lr must be a positive number, got -1"),
        (
            {"envs": ["bcn"], "partitions": {"fixed": ["groups"]}},
            "partition 'groups': bcn has no reward groups",
        ),
        ({"envs": [{"name": "hallway", "args": {"chain_length": 0}}]}, "hallway: chain_length"),
    ],
)
def test_bad_study_configs_name_the_problem_with_exit_code_2(tmp_path, capsys, change, message):
    config = tmp_path / "bad.yaml"
    config.write_text(yaml.safe_dump({**TINY, **change}))
    with pytest.raises(SystemExit) as exit_info:
        main(["study", "--config", str(config), "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_different_study_in_the_same_folder_is_refused(finished, capsys):
    out, _ = finished
    config = out.parent / "other.yaml"
    config.write_text(yaml.safe_dump({**TINY, "seeds": [5]}))
    with pytest.raises(SystemExit):
        main(["study", "--config", str(config), "--out", str(out)])
    assert "holds a different study" in capsys.readouterr().err


def test_every_preset_loads_and_expands(tmp_path):
    from locfacmac.envs import make_env
    from partitioning import Partition
    from studies.cells import env_cells
    from studies.presets import preset_names
    from studies.study_config import load_study

    external = {"vmas-navigation", "vmas-dispersion", "mpe2-simple-spread"}
    continuous = {"multi_cartpole-continuous", "bcn-continuous"}
    assert {
        "quick",
        "hallway",
        "multi_cartpole",
        "bcn",
        "ablation-hallway",
        "scale",
        *external,
        *continuous,
    } <= set(preset_names())
    for name in preset_names():
        study = load_study(preset=name)
        for entry in study.envs:
            env = make_env(entry.name, **entry.args)
            # an env without a true graph counts hops on the discovered one: a stand-in here
            found = None if env.true_graph() is not None else nx.path_graph(env.n_agents)
            cells = env_cells(study, entry, env, [Partition.singletons(env.n_agents)], found)
            assert cells and len({c.path for c in cells}) == len(cells)


def test_dotted_settings_replace_one_field_of_a_section(capsys, tmp_path):
    from studies.cli import parse_pairs
    from studies.study_config import load_study

    # graph=true is JSON true: a text field takes it as the word typed
    settings = parse_pairs(
        ["partitions.top=1", "partitions.graph=true", "train.num_envs=16", "steps=1000"], "--set"
    )
    study = load_study(preset="hallway", overrides=settings)
    assert (study.partitions.top, study.partitions.fixed, study.partitions.graph) == (1, ("groups",), "true")
    assert study.train == {"threads": 1, "num_envs": 16} and study.steps == 1000
    for setting, message in (
        ("partitions.nope=1", "partitions: unknown setting 'nope'"),
        ("colours.top=1", "a dotted setting is SECTION.FIELD with SECTION one of"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(["study", "--preset", "hallway", "--out", str(tmp_path / "out"), "--set", setting])
        assert exit_info.value.code == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_ray_task_on_a_node_without_the_study_folder_sends_its_files_back(finished, tmp_path):
    from studies.backends import ray_cell
    from studies.cell_run import unpack_dir

    out, _ = finished
    cell_dir = next(p.parent for p in out.rglob("result.json") if "qmix" in str(p))
    config = yaml.safe_load((cell_dir / "config.yaml").read_text())
    # a token that does not match: the task cannot see the study folder, so it trains in scratch
    result, files, _ = ray_cell("not-this-study", str(out), "elsewhere", config, 8, 12_345, b"")
    assert result["status"] == "done" and files is not None
    unpack_dir(files, tmp_path)
    assert {"config.yaml", "metrics.csv", "final.pt", "result.json"} <= {p.name for p in tmp_path.iterdir()}
    assert rows_without_timing(tmp_path / "metrics.csv") == rows_without_timing(cell_dir / "metrics.csv")


def crash_in_qmix(cell_dir, config, episodes, eval_seed):
    """A cell worker that dies outright (no exception to catch) in the qmix cell."""
    from studies.cell_run import run_cell

    if "/qmix/" in cell_dir:
        Path(cell_dir).mkdir(parents=True, exist_ok=True)
        (Path(cell_dir) / "metrics.csv").write_text("t_env\n")  # it had started
        os._exit(1)
    return run_cell(cell_dir, config, episodes, eval_seed)


def test_a_worker_that_dies_fails_its_cell_and_the_others_run(tmp_path, monkeypatch):
    from studies.backends import run_local
    from studies.pipeline import plan_cells

    study = study_from_mapping(
        {
            **TINY,
            "algorithms": ["qmix", "locfacmac"],
            "discovery": {"enabled": False},
            "partitions": {"top": 0, "fixed": ["groups"]},
        }
    )
    cells = plan_cells(study, tmp_path, show_progress=False)
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parents[1]))  # the workers import this module
    work = "tests.test_study:crash_in_qmix"
    outcome = {c.alg: r for c, r in run_local(tmp_path, cells, episodes=4, eval_seed=0, workers=1, work=work)}
    assert outcome["qmix"]["status"] == "failed" and "worker process died" in outcome["qmix"]["error"]
    assert outcome["locfacmac"]["status"] == "done"


REPEATS = dict(
    TINY,
    name="repeats",
    discovery={"enabled": False},
    partitions={"top": 0, "fixed": ["singletons", "single"]},
    algorithms=["ippo", "locppo", "facmac", "locfacmac"],
    kappas=[0],
    steps=400,
    train={**TINY["train"], "num_envs": 4},
)


def test_a_variant_that_trains_another_cells_run_shares_it_instead_of_training_it_again(tmp_path):
    from locfacmac.train_config import train_config_from_dict
    from locfacmac.training import train

    summary = run_study(study_from_mapping(REPEATS), tmp_path, workers=2, show_progress=False)
    cells = {r["path"]: r["same_as"] for r in csv.DictReader((tmp_path / "cells.csv").open())}
    # Loc-PPO over singletons at kappa 0 is IPPO; Loc-FACMAC over one block is FACMAC
    repeats = {path: same for path, same in cells.items() if same}
    assert repeats == {
        "h22/locppo/singletons/kappa0/seed0": "h22/ippo/singletons/kappa0/seed0",
        "h22/locfacmac/single/kappa0/seed0": "h22/facmac/single/kappa0/seed0",
    }
    assert (summary.cells, summary.done) == (6, 6)
    assert not any((tmp_path / path).exists() for path in repeats)
    rows = {r["variant"]: r for r in csv.DictReader((tmp_path / "results.csv").open())}
    assert rows["locppo[singletons, kappa 0]"]["absolute_return"] == rows["ippo"]["absolute_return"]
    assert "on h22, **locppo[singletons, kappa 0]** is **ippo**" in (tmp_path / "report.md").read_text()
    # the premise: the repeat, trained itself, logs exactly what the cell it shares logged
    repeat = "h22/locppo/singletons/kappa0/seed0"
    config = yaml.safe_load((tmp_path / repeats[repeat] / "config.yaml").read_text())
    mine = dict(config, alg="locppo", partition="singletons", kappa=0)
    train(train_config_from_dict(mine, tmp_path / "own"), tmp_path / "own", show_progress=False)
    assert rows_without_timing(tmp_path / "own" / "metrics.csv") == rows_without_timing(
        tmp_path / repeats[repeat] / "metrics.csv"
    )
