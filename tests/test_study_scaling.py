"""The locality dividend: shares of the reference against N, Loc-FACMAC's margin and its trend."""

from types import SimpleNamespace

import numpy as np
import pytest

from studies.results import aggregate
from studies.scaling import dividend_section, margins, share_rows, team_sizes, verdict

BASE = {"partition": "top0", "kappa": 1, "setting": "default", "n_blocks": 1, "mixer_cost": 1}


def row(env: str, alg: str, seed: int, share: float, status: str = "done") -> dict:
    variant = alg if alg == "facmac" else f"{alg}[top0]"
    return {
        **BASE,
        "env": env,
        "alg": alg,
        "variant": variant,
        "seed": seed,
        "status": status,
        "absolute_return": 100 * share,
        "final_return": 100 * share,
        "absolute_fraction_of_reference": share if status == "done" else float("nan"),
        "final_fraction_of_reference": share,
        "wall_s_to_50_reference": float("nan"),
        "wall_s_to_90_reference": float("nan"),
        "auc": 0.0,
        "steps_to_90": float("nan"),
        "wall_s": 1.0,
    }


def cell(env_key: str, env: str, n: int, alg: str) -> SimpleNamespace:
    blocks = (tuple(range(n)),) if alg == "facmac" else tuple((a,) for a in range(n))
    return SimpleNamespace(env=env_key, alg=alg, blocks=blocks, config=SimpleNamespace(env=env))


def study(margin_at: dict[int, list[float]], base: float = 0.5):
    """multi_cartpole at each N of ``margin_at``, FACMAC at ``base`` on every seed and
    Loc-FACMAC that much above it, seed by seed; and one bcn size (not a family)."""
    rows, cells = [], [cell("bcn-3x3", "bcn", 9, "facmac")]
    for n, extra in margin_at.items():
        key = f"carts-{n}"
        for alg in ("locfacmac", "facmac"):
            cells.append(cell(key, "multi_cartpole", n, alg))
            for seed, m in enumerate(extra):
                rows.append(row(key, alg, seed, base + (m if alg == "locfacmac" else 0.0)))
    rows.append(row("bcn-3x3", "facmac", 0, 0.3))
    return rows, cells


def test_only_envs_run_at_several_team_sizes_form_a_family():
    _, cells = study({6: [0.1], 12: [0.1]})
    assert team_sizes(cells) == {"multi_cartpole": {6: "carts-6", 12: "carts-12"}}


def test_margins_pair_seeds_and_drop_those_one_side_lacks():
    rows, cells = study({6: [0.1, 0.2, 0.3], 12: [0.0, 0.1, 0.2]})
    rows = [r for r in rows if not (r["env"] == "carts-12" and r["alg"] == "facmac" and r["seed"] == 2)]
    sizes = team_sizes(cells)["multi_cartpole"]
    found = margins(sizes, rows, share_rows("multi_cartpole", sizes, rows, aggregate(rows)))
    np.testing.assert_allclose(found[6], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(found[12], [0.0, 0.1])


@pytest.mark.parametrize(
    "margin_at, said",
    [
        ({6: [0.0, 0.01, 0.02], 12: [0.1, 0.11, 0.12], 24: [0.2, 0.21, 0.22]}, "**grows with N**"),
        ({6: [0.2, 0.21, 0.22], 12: [0.1, 0.11, 0.12], 24: [0.0, 0.01, 0.02]}, "**shrinks as N grows**"),
        ({6: [-0.2, 0.0, 0.2], 12: [0.2, -0.2, 0.0], 24: [0.0, 0.2, -0.2]}, "**no clear trend with N**"),
        ({6: [0.0], 12: [0.1], 24: [0.2]}, "no interval and no verdict"),
    ],
)
def test_the_verdict_reads_the_slopes_interval(margin_at, said):
    rows, cells = study(margin_at)
    sizes = team_sizes(cells)["multi_cartpole"]
    text = verdict(
        "multi_cartpole", margins(sizes, rows, share_rows("multi_cartpole", sizes, rows, aggregate(rows)))
    )
    assert said in text
    assert f"at N = 6 and {np.mean(margin_at[24]):+.3f} at N = 24" in text


def test_the_report_section_draws_the_figure_and_tabulates_every_size(tmp_path):
    rows, cells = study({6: [0.1, 0.2], 12: [0.3, 0.4]})
    rows.append(row("carts-12", "locfacmac", 2, 0.9, status="failed"))
    lines, scaling = dividend_section(tmp_path, cells, rows, aggregate(rows))
    assert (tmp_path / "figures" / "multi_cartpole_dividend.png").stat().st_size > 0
    table = [line for line in lines if line.startswith("| 6 ") or line.startswith("| 12 ")]
    assert table[0].endswith("| +0.150 |") and table[1].endswith("| +0.350 |")
    ours = {r["n_agents"]: r for r in scaling if r["alg"] == "locfacmac"}
    assert ours[12]["seeds"] == 2 and ours[12]["share_mean"] == pytest.approx(0.85)
    assert not any(r["env"] == "bcn" for r in scaling)


def test_a_study_at_one_team_size_has_no_dividend_section(tmp_path):
    rows, cells = study({6: [0.1, 0.2]})
    assert dividend_section(tmp_path, cells, rows, aggregate(rows)) == ([], [])
