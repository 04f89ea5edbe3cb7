"""Deformable (paper 001) ordering claims judged on per-seed values with a tolerance (lfd.claims).

The per-seed data are synthetic: two methods with a known spread whose means differ by a chosen
number of standard errors of the difference, SE = sqrt(sd_a^2/n_a + sd_b^2/n_b).
"""

import math

import numpy as np
import pandas as pd
import pytest

from lfd.claims import SimilarTolerance, judge_seed_ordering, load_deformable_claims
from lfd.config import CONF_DIR

TOL = SimilarTolerance(rtol=0.35, z=2.0)
DEFORMABLE = ("rope_tighten", "rope_pipe", "towel_flatten", "whiteboard_erase")


def _seeds(mean: float, sd: float, n: int = 5) -> np.ndarray:
    """n values with exactly this mean and sample sd (ddof=1)."""
    base = np.linspace(-1.0, 1.0, n)
    return mean + sd * base / base.std(ddof=1)


def _pair(k_se: float, sd: float = 0.003, n: int = 5, a: float = 0.0101):
    """Values of ``ours`` and ``kinematic`` whose means differ by ``k_se`` SE (kinematic higher)."""
    se = math.sqrt(2 * sd**2 / n)
    return {"ours": _seeds(a, sd, n), "kinematic": _seeds(a + k_se * se, sd, n)}


def test_the_pipe_case_a_difference_of_0_3_se_is_a_tie():
    j = judge_seed_ordering("ours < kinematic", _pair(0.3), TOL)
    assert j.verdict == "tie" and j.held is False
    assert j.margins == (pytest.approx(0.3),)
    assert j.ours.startswith("ours (0.0101) < kinematic (0.0107): 0.3 SE") and j.ours.endswith("tie")


def test_a_difference_of_5_se_holds():
    j = judge_seed_ordering("ours < kinematic", _pair(5.0), TOL)
    assert j.verdict == "held" and j.held is True and j.margins == (pytest.approx(5.0),)
    assert "5.0 SE" in j.ours and "tie" not in j.ours


def test_the_rule_is_z_standard_errors_whatever_the_spread():
    for sd in (1e-4, 0.01, 1.0):  # the verdict depends on the margin in SE, not the units
        assert judge_seed_ordering("ours < kinematic", _pair(1.9, sd=sd), TOL).verdict == "tie"
        assert judge_seed_ordering("ours < kinematic", _pair(2.1, sd=sd), TOL).verdict == "held"
    # a stricter file (z = 3) makes the same 2.5 SE a tie
    assert judge_seed_ordering("ours < kinematic", _pair(2.5), SimilarTolerance(rtol=0.35, z=3.0)).verdict == "tie"


def test_a_reversed_ordering_is_not_held():
    j = judge_seed_ordering("ours < kinematic", _pair(-5.0), TOL)
    assert j.verdict == "not held" and j.held is False and j.margins == (pytest.approx(-5.0),)
    assert j.ours.startswith("kinematic") and "reversed" in j.ours
    # reversed, but within the seeds' spread: a tie, not a reversal
    assert judge_seed_ordering("ours < kinematic", _pair(-0.5), TOL).verdict == "tie"


def test_a_missing_method_is_not_judged():
    v = _pair(5.0)
    del v["kinematic"]
    j = judge_seed_ordering("ours < kinematic", v, TOL)
    assert j.verdict == "not judged" and j.held is None and j.margins == ()
    assert "kinematic (not run)" in j.ours
    # a cell that did not finish, or a single seed, leaves the claim unjudged too
    assert judge_seed_ordering("ours < kinematic", _pair(5.0), TOL, n_failed={"ours": 1}).verdict == "not judged"
    assert judge_seed_ordering("ours < kinematic", {"ours": [0.01], "kinematic": [0.02]}, TOL).verdict == "not judged"


def test_a_chain_holds_only_where_every_step_holds():
    sd, n = 0.003, 5
    se = math.sqrt(2 * sd**2 / n)
    v = {
        "ours": _seeds(0.01, sd),
        "force_default_gains": _seeds(0.01 + 5 * se, sd),
        "kinematic": _seeds(0.01 + 5.3 * se, sd),
    }
    j = judge_seed_ordering("ours < force_default_gains < kinematic", v, TOL)
    assert j.verdict == "tie" and j.margins == (pytest.approx(5.0), pytest.approx(0.3))
    v["kinematic"] = _seeds(0.01 + 10 * se, sd)
    assert judge_seed_ordering("ours < force_default_gains < kinematic", v, TOL).verdict == "held"


def test_a_lost_knot_is_the_worst_outcome():
    v = _pair(0.3)
    v["kinematic"] = np.r_[v["kinematic"][:4], np.inf]  # one knot came undone: no loop diameter
    j = judge_seed_ordering("ours < kinematic", v, TOL, undefined="knot lost")
    assert j.verdict == "held" and "kinematic (knot lost 1/5)" in j.ours
    assert judge_seed_ordering("kinematic < ours", v, TOL).verdict == "not held"


def test_the_report_table_judges_per_seed_cells_and_keeps_its_columns():
    from lfd.experiments.deformable import PRIMARY_METRICS
    from lfd.experiments.deformable_report import _claims_table

    rows = []
    for m, vals in _pair(0.3, a=0.0101).items():
        for s, x in enumerate(vals):
            rows.append(
                {
                    "scene": "length_m=1.3",
                    "variant": f"method={m}",
                    "seed": s,
                    "stage": "wrap",
                    "status": "ok",
                    "slack_m": x,
                }
            )
    claims = [
        {"text": "pipe", "scene": "length_m=1.3", "stage": "wrap", "metric": "slack_m", "relation": "ours < kinematic"},
        {
            "text": "not run here",
            "scene": "length_m=1.6",
            "stage": "wrap",
            "metric": "slack_m",
            "relation": "ours < kinematic",
        },
    ]
    tab = _claims_table(pd.DataFrame(rows), claims, TOL, PRIMARY_METRICS["pipe"])
    assert list(tab.columns) == ["claim", "scene", "metric", "paper", "ours", "held"]
    assert len(tab) == 1 and tab.held[0] == "tie" and "0.3 SE" in tab.ours[0]


@pytest.mark.parametrize("study", DEFORMABLE)
def test_deformable_claim_files_state_a_tolerance_no_looser_than_the_sculpting_one(study):
    from lfd.claims import load_claims

    sculpt = load_claims(CONF_DIR / "claims" / "sculpt.yaml").similar
    cs = load_deformable_claims(CONF_DIR / "claims" / f"{study}.yaml")
    assert cs.claims and cs.similar.z >= sculpt.z and cs.similar.rtol <= sculpt.rtol


def test_bad_deformable_claim_files_are_refused(tmp_path):
    f = tmp_path / "c.yaml"
    claim = "claims:\n  - {text: x, scene: default, stage: erase, metric: erased_fraction, relation: 'kinematic < ours'"
    f.write_text(claim + "}\n")
    with pytest.raises(ValueError, match="similar"):
        load_deformable_claims(f)
    f.write_text("similar: {rtol: 0.35, z: 2.0}\n" + claim + ", approx: 1.0}\n")
    with pytest.raises(ValueError, match="approx"):
        load_deformable_claims(f)
    f.write_text("similar: {rtol: 0.35, z: -1}\n" + claim + "}\n")
    with pytest.raises(ValueError, match="similar.z"):
        load_deformable_claims(f)
