"""The across-seed statistics of a study report and the study grid's expansion."""

import numpy as np
import pytest

from groundwork.errors import InvalidInput
from locfacmac.envs import make_env
from partitioning import Partition
from partitioning.spec import PartitionSpec
from studies.cells import env_cells, labelled_partitions
from studies.stats import (
    bootstrap_mean_band,
    improvement_percent,
    iqm,
    probability_of_improvement,
    probability_of_improvement_interval,
    stratified_bootstrap,
)
from studies.study_config import EnvEntry, study_from_mapping


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm(np.array([0, 1, 2, 3, 4, 5, 6, 100])) == pytest.approx(np.mean([2, 3, 4, 5]))


def test_probability_of_improvement_counts_pairs_and_ties_half():
    assert probability_of_improvement([np.array([2.0, 3.0])], [np.array([1.0, 2.0])]) == pytest.approx(0.875)
    # averaged over tasks, each task weighted equally whatever its number of runs
    assert probability_of_improvement(
        [np.array([1.0]), np.array([0.0, 0.0])], [np.array([0.0]), np.array([1.0])]
    ) == pytest.approx(0.5)


def test_the_interval_of_probability_of_improvement_holds_it_and_narrows_with_seeds():
    rng = np.random.default_rng(0)
    few = [np.array([0.9, 0.1, 1.2])], [np.array([0.5, 0.0, 1.0])]  # they overlap
    many = [rng.normal(1.0, 1.0, 60)], [rng.normal(0.0, 1.0, 60)]
    (lo_few, hi_few), (lo_many, hi_many) = (probability_of_improvement_interval(*xy) for xy in (few, many))
    assert lo_few <= probability_of_improvement(*few) <= hi_few
    assert lo_many <= probability_of_improvement(*many) <= hi_many
    assert hi_many - lo_many < hi_few - lo_few and lo_many > 0.5  # 60 seeds a side: X is better
    assert probability_of_improvement_interval([np.ones(4)], [np.zeros(4)]) == (1.0, 1.0)


def test_the_statistics_agree_with_rliable():
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(1)
    x, y = rng.normal(1.0, 1.0, (8, 1)), rng.normal(0.5, 1.0, (8, 1))  # rliable: [runs, tasks]
    assert iqm(x[:, 0]) == pytest.approx(metrics.aggregate_iqm(x))
    assert probability_of_improvement([x[:, 0]], [y[:, 0]]) == pytest.approx(
        metrics.probability_of_improvement(x, y)
    )


def test_stratified_bootstrap_resamples_within_each_task():
    low, high = stratified_bootstrap([np.full(5, 2.0)], np.mean)
    assert (low, high) == (2.0, 2.0)
    # a task of constant 0 and a task of constant 10, pooled: every replicate keeps both tasks' sizes
    low, high = stratified_bootstrap([np.zeros(3), np.full(1, 10.0)], np.mean)
    assert low == high == pytest.approx(2.5)
    low, high = stratified_bootstrap([np.arange(20.0)], np.mean, seed=1)
    assert low < 9.5 < high and high - low < 10


def test_the_curve_band_holds_the_mean_curve():
    curves = np.random.default_rng(0).normal(size=(5, 7)).cumsum(1)
    low, high = bootstrap_mean_band(curves)
    assert np.all(low <= curves.mean(0) + 1e-12) and np.all(curves.mean(0) <= high + 1e-12)


def test_improvement_is_in_percent_of_the_baselines_magnitude():
    assert improvement_percent(1.5, 1.0) == pytest.approx(50.0)
    assert improvement_percent(-1.0, -2.0) == pytest.approx(50.0)
    assert np.isnan(improvement_percent(1.0, 0.0))


def test_partitions_found_twice_are_one_labelled_with_both_names():
    a, b = Partition([[0, 1], [2, 3]]), Partition([[0, 1, 2, 3]])
    merged = labelled_partitions([("top0", a), ("top1", b), ("groups", a)])
    assert merged == [("top0=groups", a), ("top1", b)]


def test_baselines_get_one_cell_per_seed_and_locfacmac_one_per_partition_and_kappa():
    study = study_from_mapping(
        {
            "envs": [{"name": "hallway", "args": {"groups": [[0, 1], [2, 3]]}}],
            "algorithms": ["locfacmac", "facmac", "iql"],
            "kappas": [0, 1],
            "seeds": [0, 1],
            "partitions": {"top": 1, "fixed": ["groups", {"mine": [[0], [1, 2, 3]]}]},
        }
    )
    entry = study.envs[0]
    env = make_env(entry.name, **entry.args)
    cells = env_cells(study, entry, env, [Partition([[0, 1], [2, 3]])], None)
    by_alg = {alg: [c for c in cells if c.alg == alg] for alg in ("locfacmac", "facmac", "iql")}
    assert len(by_alg["locfacmac"]) == 2 * 2 * 2  # partitions top0=groups and mine, 2 kappas, 2 seeds
    assert {c.partition for c in by_alg["locfacmac"]} == {"top0=groups", "mine"}
    assert [(c.partition, c.kappa) for c in by_alg["facmac"]] == [("single", 0), ("single", 0)]
    assert [(c.partition, c.kappa) for c in by_alg["iql"]] == [("singletons", 0), ("singletons", 0)]
    # kappa-hop neighbourhoods on the true graph (a clique per group): N_1({0}) = {0, 1}, N_1({1, 2, 3}) = all four
    cost = {(c.partition, c.kappa): c.mixer_cost for c in by_alg["locfacmac"]}
    assert cost == {("top0=groups", 0): 4, ("top0=groups", 1): 4, ("mine", 0): 4, ("mine", 1): 6}
    assert by_alg["locfacmac"][0].config.partition == PartitionSpec.of(Partition([[0, 1], [2, 3]]))
    assert isinstance(entry, EnvEntry)


def test_a_partitions_json_candidate_is_a_fixed_reference_too(tmp_path):
    import json

    (tmp_path / "partitions.json").write_text(
        json.dumps(
            {
                "n_agents": 4,
                "kappa": 1,
                "candidates": [{"blocks": [[0, 1, 2], [3]]}, {"blocks": [[0], [1, 2, 3]]}],
            }
        )
    )
    spec = f"{tmp_path}/partitions.json#1"
    study = study_from_mapping(
        {
            "envs": [{"name": "hallway", "args": {"groups": [[0, 1], [2, 3]]}}],
            "algorithms": ["lomaq"],
            "seeds": [0],
            "discovery": {"enabled": False},
            "partitions": {"top": 0, "fixed": [spec, {"named": spec}]},
        }
    )
    entry = study.envs[0]
    cells = env_cells(study, entry, make_env(entry.name, **entry.args), [], None)
    assert len(cells) == 1 and cells[0].blocks == ((0,), (1, 2, 3))
    assert cells[0].partition == "partitions-1=named"


def test_settings_are_a_dimension_of_the_grid_with_their_own_paths_and_variants():
    study = study_from_mapping(
        {
            "envs": [{"name": "hallway", "args": {"groups": [[0, 1], [2, 3]]}}],
            "algorithms": ["locfacmac", "qmix"],
            "seeds": [0, 1],
            "partitions": {"top": 0, "fixed": ["groups"]},
            "discovery": {"enabled": False},
            "settings": {"default": {}, "paper": {"num_envs": 2}},
        }
    )
    entry = study.envs[0]
    cells = env_cells(study, entry, make_env(entry.name, **entry.args), [], None)
    assert len(cells) == 2 * 2 * 2  # algorithms x settings x seeds
    paper = [c for c in cells if c.setting == "paper"]
    assert {c.config.num_envs for c in paper} == {2} and {
        c.config.num_envs for c in cells if c not in paper
    } == {8}
    assert {c.variant for c in paper} == {"locfacmac[groups] +paper", "qmix +paper"}
    assert all("/paper/seed" in c.path for c in paper) and all(
        "/kappa1/seed" in c.path for c in cells if c not in paper
    )
    with pytest.raises(InvalidInput, match="study setting paper: train.env is set per cell"):
        study_from_mapping({"settings": {"paper": {"env": "bcn"}}})


def test_the_report_names_comparisons_only_where_loc_facmac_meets_a_baseline():
    from studies.report import compares

    def study(*algorithms):
        return study_from_mapping(
            {"envs": [{"name": "hallway"}], "algorithms": list(algorithms), "discovery": {"enabled": False}}
        )

    assert compares(study("locfacmac", "qmix"))
    assert not compares(study("locfacmac"))
    assert not compares(study("lomaq", "qmix"))
