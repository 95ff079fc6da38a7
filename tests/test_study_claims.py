"""The paper's claims checked on a study's aggregates (``studies.claims``)."""

from studies.claims import paper_claims
from studies.results import aggregate


def row(alg, partition, seed, final, n_blocks):  # final: the headline (absolute) return
    return {
        "env": "e",
        "alg": alg,
        "partition": partition,
        "variant": alg if partition == "single" else f"{alg}[{partition}]",
        "kappa": 1,
        "setting": "default",
        "seed": seed,
        "status": "done",
        "final_return": -final,  # reversed: the claims read the absolute metric, not the final return
        "absolute_return": final,
        "n_blocks": n_blocks,
        "mixer_cost": 0,
        "auc": final,
        "steps_to_90": float("nan"),
        "wall_s": 1.0,
        "final_fraction_of_reference": float("nan"),
        "absolute_fraction_of_reference": float("nan"),
        "wall_s_to_50_reference": float("nan"),
        "wall_s_to_90_reference": float("nan"),
    }


def grid(scores):
    """Rows for ``{(alg, partition, n_blocks): [final per seed]}``."""
    return [
        row(alg, part, s, v, k) for (alg, part, k), values in scores.items() for s, v in enumerate(values)
    ]


def claims_of(scores):
    rows = grid(scores)
    return {c["claim"]: c for c in paper_claims(rows, aggregate(rows), "e")}


def test_orderings_compare_each_algorithms_best_variant():
    found = claims_of(
        {
            ("locfacmac", "pairs", 3): [5.0, 6.0, 7.0],
            ("locfacmac", "halves", 2): [1.0, 1.0, 1.0],
            ("facmac", "single", 1): [2.0, 3.0, 4.0],
            ("lomaq", "pairs", 3): [1.0, 2.0, 3.0],
            ("qmix", "single", 1): [2.0, 2.5, 3.5],
        }
    )
    loc = found["Loc-FACMAC > FACMAC"]
    assert loc["holds"] is True
    assert loc["evidence"].startswith("locfacmac[pairs] 6 against facmac 3; P(improvement) 1;")
    assert "intervals separated" in loc["evidence"]
    lomaq = found["LOMAQ > QMIX"]
    assert lomaq["holds"] is False and "intervals overlap" in lomaq["evidence"]


def test_more_blocks_takes_the_best_variant_at_each_block_count():
    found = claims_of(
        {
            ("locfacmac", "pairs", 3): [6.0],
            ("locfacmac", "other3", 3): [0.5],
            ("locfacmac", "halves", 2): [4.0],
            ("facmac", "single", 1): [2.0],
            ("lomaq", "singletons", 6): [1.0],
            ("lomaq", "halves", 2): [3.0],
            ("qmix", "single", 1): [2.0],
        }
    )
    loc = found["more blocks is better for Loc-FACMAC"]
    assert loc["holds"] is True
    assert (
        "1 block 2 (facmac), 2 blocks 4 (locfacmac[halves]), 3 blocks 6 (locfacmac[pairs])" in loc["evidence"]
    )
    assert loc["evidence"].endswith("Spearman 1")
    lomaq = found["more blocks is better for LOMAQ"]
    assert lomaq["holds"] is False and "6 blocks 1 (lomaq[singletons])" in lomaq["evidence"]


def test_claims_the_study_cannot_speak_to_are_left_out():
    found = claims_of({("locfacmac", "pairs", 3): [6.0], ("qmix", "single", 1): [2.0]})
    assert found == {}
    found = claims_of({("locfacmac", "pairs", 3): [6.0], ("facmac", "single", 1): [2.0]})
    assert sorted(found) == ["Loc-FACMAC > FACMAC", "more blocks is better for Loc-FACMAC"]


def test_loc_ppo_is_checked_against_mappo_beside_the_papers_claims():
    found = claims_of(
        {
            ("locppo", "pairs", 3): [4.0, 5.0, 6.0],
            ("mappo", "single", 1): [1.0, 1.5, 2.0],
            ("ippo", "singletons", 6): [3.0, 3.0, 3.0],
        }
    )
    assert sorted(found) == ["Loc-PPO > MAPPO", "more blocks is better for Loc-PPO"]
    assert found["Loc-PPO > MAPPO"]["holds"] is True
    assert found["Loc-PPO > MAPPO"]["evidence"].startswith("locppo[pairs] 5 against mappo 1.5;")


def test_one_seed_gives_no_interval_and_no_probability():
    found = claims_of({("locfacmac", "pairs", 3): [6.0], ("facmac", "single", 1): [2.0]})
    loc = found["Loc-FACMAC > FACMAC"]
    assert loc["holds"] is True
    assert loc["evidence"] == (
        "locfacmac[pairs] 6 against facmac 2; one seed on a side: no interval and no P(improvement)"
    )
