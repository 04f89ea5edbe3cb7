"""Sculpting media (sim/medium), the claims judged per outcome (lfd.claims), and the
study over media (sculpt_media): properties from physics, hand-made tables, paths."""

import math

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from lfd.claims import ClaimSet, OutcomeTolerance, SimilarTolerance, judge_claim, load_claims, task_success
from lfd.config import CONF_DIR, MEDIUM_SCHEMAS, register_configs, validate
from lfd.experiments.sculpt_generalize import plan_deviation
from lfd.paths import DEFAULT_MEDIUM
from lfd.sim.sculpt.device import SculptWorld
from lfd.sim.sculpt.params import MEDIA, CoupledClayParams, MediumParams, ViscoelasticParams

CLAIMS = CONF_DIR / "claims" / "sculpt.yaml"


def _compose(*overrides):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


# ------------------------------------------------------------------- media
def test_smooth_medium_force_is_linear_in_speed_at_fixed_depth():
    w = SculptWorld(medium=ViscoelasticParams())
    for d in (0.004, 0.012, 0.02):
        f0 = np.array(w.env_force(d, 0.0, 0.0))
        for v in (1e-6, 1e-3, 5e-3, 2e-2):
            # normal: f(v) - f(0) proportional to v (no yield switch), and odd in v
            fn1 = np.array(w.env_force(d, v, 0.0)) - f0
            fn2 = np.array(w.env_force(d, 2 * v, 0.0)) - f0
            fnm = np.array(w.env_force(d, -v, 0.0)) - f0
            assert fn2[0] == pytest.approx(2 * fn1[0], rel=1e-12)
            assert fnm[0] == pytest.approx(-fn1[0], rel=1e-12)
            # parallel: no Coulomb term, f_p = -c_p(d) xd_p
            fp1 = w.env_force(d, 0.0, v)[1]
            assert w.env_force(d, 0.0, 2 * v)[1] == pytest.approx(2 * fp1, rel=1e-12)
            assert fp1 < 0
        # elastic: at rest inside it pushes the tool out with k_e d (the clay, plastic, does not)
        assert f0[0] == pytest.approx(-w.medium.k_e * d) and f0[1] == 0.0
        assert SculptWorld().env_force(d, 0.0, 0.0) == (0.0, 0.0)
    assert w.env_force(-0.001, 0.01, 0.01) == (0.0, 0.0)
    # the clay, by contrast, jumps at small speeds (yield switch at v_0 = 1 mm/s)
    clay = SculptWorld()
    jump = clay.env_force(0.012, 1e-4, 0.0)[0] - clay.env_force(0.012, 0.0, 0.0)[0]
    smooth = w.env_force(0.012, 1e-4, 0.0)[0] - w.env_force(0.012, 0.0, 0.0)[0]
    assert abs(jump) > 10 * abs(smooth)


def test_smooth_medium_stiffness_is_the_flat_punch_formula():
    m = ViscoelasticParams()
    e_star = m.E / (1 - m.nu**2)
    assert m.k_e == pytest.approx(2 / math.sqrt(math.pi) * e_star * math.sqrt(m.w * m.e))
    assert 150 < m.k_e < 250  # N/m: 16 mm of depth holds ~3 N, the clay's force scale


def test_coupled_clay_normal_force_depends_on_parallel_motion():
    clay, coupled = SculptWorld(), SculptWorld(medium=CoupledClayParams())
    d, vn = 0.015, 0.002
    fn_still = coupled.env_force(d, vn, 0.0)[0]
    fn_cut = coupled.env_force(d, vn, 0.01)[0]
    fn_back = coupled.env_force(d, vn, -0.01)[0]
    assert fn_cut < fn_still  # the chip pushes the tool up (out of the clay, -x_n)
    assert fn_back == pytest.approx(fn_cut)  # thrust ~ |cutting force|, either direction
    assert fn_still == clay.env_force(d, vn, 0.0)[0]  # no parallel motion: the clay
    # the thrust is Merchant's tan(beta - alpha) |F_c|; rake 0: mu_c times the cutting force
    m = coupled.medium
    f_c = 2 * m.tau_y * m.w * d * math.tanh(0.01 / m.v_0) + m.mu_p * m.w * d / m.delta * 0.01
    assert fn_cut - fn_still == pytest.approx(-m.mu_c * f_c)
    assert CoupledClayParams(rake_deg=10.0).thrust_ratio < m.thrust_ratio == pytest.approx(m.mu_c)
    # the parallel force is the clay's; the clay's normal force ignores parallel motion
    assert coupled.env_force(d, vn, 0.01)[1] == clay.env_force(d, vn, 0.01)[1]
    assert clay.env_force(d, vn, 0.01)[0] == clay.env_force(d, vn, 0.0)[0]


def test_media_reject_bad_constants():
    with pytest.raises(ValueError, match="nu"):
        ViscoelasticParams(nu=0.6)
    with pytest.raises(ValueError, match="E must be > 0"):
        ViscoelasticParams(E=0.0)
    with pytest.raises(ValueError, match="rake_deg"):
        CoupledClayParams(rake_deg=75.0)
    with pytest.raises(ValueError, match="name"):
        MediumParams(name="Bad Name")
    assert CoupledClayParams(rake_deg=-10.0).thrust_ratio > CoupledClayParams().thrust_ratio


@pytest.mark.parametrize("medium", sorted(MEDIA))
def test_medium_group_composes_to_its_simulator_class(medium):
    cfg = _compose("task=sculpt", f"sim/medium={medium}")
    c = validate(cfg)
    params = c.sim.medium.to_params()
    assert type(params) is MEDIA[medium] and params.name == medium
    assert params == MEDIA[medium]()  # the YAML's numbers are the documented defaults
    # config schema and simulator class agree in fields, defaults and rejected values
    import dataclasses

    cfg_cls = MEDIUM_SCHEMAS[medium]
    assert {f.name: f.default for f in dataclasses.fields(cfg_cls)} == {
        f.name: f.default for f in dataclasses.fields(MEDIA[medium])
    }
    for f in dataclasses.fields(cfg_cls):
        if f.name == "name":
            continue
        for bad in (-1.0, float("nan"), 1e9):
            res = []
            for cls in (cfg_cls, MEDIA[medium]):
                try:
                    cls(**{f.name: bad})
                    res.append(False)
                except ValueError:
                    res.append(True)
            assert res[0] == res[1], (medium, f.name, bad)


def test_default_medium_and_coupled_clay_repeat_the_clay():
    sim = OmegaConf.load(CONF_DIR / "sim" / "sculpt.yaml")
    assert {"medium": DEFAULT_MEDIUM} in list(sim.defaults)
    clay = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "sim" / "medium" / "clay.yaml"))
    coupled = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "sim" / "medium" / "coupled_clay.yaml"))
    for k, v in clay.items():
        if k not in ("defaults", "name"):
            assert coupled[k] == v, k


def test_media_paths_default_unchanged_others_named():
    p = _compose("task=sculpt").paths
    assert p.demos_dir == "results/demos/sculpt/seed=0" and p.aligned == "results/aligned/sculpt/seed=0/aligned.npz"
    assert p.policy_dir == "results/policies/sculpt/method=lr,seed=0"
    assert p.cell_dir == "results/sculpt_table1/method=lr,seed=0"
    v = _compose("task=sculpt", "sim/medium=viscoelastic").paths
    assert v.demos_dir == "results/demos/sculpt/medium=viscoelastic/seed=0"
    assert v.policy_dir == "results/policies/sculpt/medium=viscoelastic/method=lr,seed=0"
    m = _compose("task=sculpt", "study=sculpt_media").paths
    assert m.cell_dir == "results/sculpt_media/medium=clay,method=lr,seed=0"  # every medium named in a study over media
    assert m.policy_dir == "results/policies/sculpt/method=lr,seed=0"  # the clay's policies are shared
    assert _compose("task=rope", "sim/medium=viscoelastic").paths.demos_dir == "results/demos/rope/seed=0"
    with pytest.raises(Exception, match="study.media"):
        validate(_compose("study=sculpt_media", "study.media=[clay,putty]"))


# --------------------------------------------------------- the claim kinds
def _cells(rows):
    """Hand-made per-seed table: rows of (token, status, E_n, E_p, dev_n, dev_p)."""
    return pd.DataFrame(rows, columns=["token", "status", "E_n", "E_p", "dev_n", "dev_p"])


CS = ClaimSet(claims=(), outcome=OutcomeTolerance(0.1, 0.1), similar=SimilarTolerance(rtol=0.35, z=2.0))


def _claim(**kw):
    return {"text": "t", "plan": (1.0, 1.0), **kw}


def _seeds(token, values, status="ok", dev=(0.01, 0.01)):
    return [(token, status, v, v, *dev) for v in values]


def test_ordering_claims_on_hand_made_tables():
    cells = _cells(
        _seeds("a", [1.0, 1.1, 0.9])
        + _seeds("b", [2.0, 2.1, 1.9])
        + _seeds("c", [2.2, 2.0, 2.4])
        + _seeds("d", [9.0, 8.0, 10.0])
    )
    assert judge_claim(_claim(kind="ordering", metric="E_n", relation="a < b ~ c < d"), cells, CS)[0] is True
    assert judge_claim(_claim(kind="ordering", metric="E_n", relation="a < b, d"), cells, CS)[0] is True
    assert judge_claim(_claim(kind="ordering", metric="E_n", relation="b < a"), cells, CS)[0] is False
    assert judge_claim(_claim(kind="ordering", metric="E_n", relation="a ~ d < b"), cells, CS)[0] is False
    held, ours = judge_claim(_claim(kind="ordering", metric="E_p", relation="a < b"), cells, CS)
    assert held and ours.startswith("a (1)")
    # a diverged method ranks after every finite error
    div = _cells(
        _seeds("a", [1.0, 1.0]) + [("b", "diverged", np.nan, np.nan, np.nan, np.nan), ("b", "ok", 0.5, 0.5, 0.0, 0.0)]
    )
    assert judge_claim(_claim(kind="ordering", metric="E_n", relation="a < b"), div, CS)[0] is True
    held, ours = judge_claim(_claim(kind="ordering", metric="E_n", relation="b < a"), div, CS)
    assert held is False and "b (diverged 1/2)" in ours
    # a method the study did not run: not judged
    assert judge_claim(_claim(kind="ordering", metric="E_n", relation="a < zz"), cells, CS)[0] is None


def test_similar_uses_the_relative_tolerance_and_the_seeds_spread():
    close = _cells(_seeds("a", [1.0, 1.0, 1.0]) + _seeds("b", [1.3, 1.3, 1.3]))  # 23 % apart, no spread
    far = _cells(_seeds("a", [1.0, 1.0, 1.0]) + _seeds("b", [2.0, 2.0, 2.0]))  # 50 % apart, no spread
    noisy = _cells(_seeds("a", [0.2, 1.0, 1.8]) + _seeds("b", [0.5, 2.0, 3.5]))  # 50 % apart, wide spread
    c = _claim(kind="similar", metric="E_n", methods=["a", "b"])
    assert judge_claim(c, close, CS)[0] is True
    assert judge_claim(c, far, CS)[0] is False
    held, ours = judge_claim(c, noisy, CS)
    assert held is True and "differ by 50 %" in ours  # the seeds cannot tell them apart
    strict = ClaimSet(claims=(), outcome=CS.outcome, similar=SimilarTolerance(rtol=0.1, z=0.0))
    assert judge_claim(c, close, strict)[0] is False
    assert (
        judge_claim(c, _cells(_seeds("a", [1.0]) + [("b", "diverged", np.nan, np.nan, np.nan, np.nan)]), CS)[0] is False
    )


def test_fails_claim_reads_held_when_the_method_fails():
    fails = _claim(kind="fails", methods=["g"], direction="both")
    succ = _claim(kind="succeeds", methods=["g"], direction="both")
    diverged = _cells([("g", "diverged", np.nan, np.nan, np.nan, np.nan)] * 3)
    off_depth = _cells(_seeds("g", [0.1, 0.1, 0.1], dev=(0.4, 0.02)))
    off_par = _cells(_seeds("g", [0.1, 0.1, 0.1], dev=(0.02, 4.0)))
    good = _cells(_seeds("g", [0.1, 0.1, 0.1], dev=(0.05, 0.05)))
    for cells in (diverged, off_depth, off_par):
        assert judge_claim(fails, cells, CS)[0] is True
        assert judge_claim(succ, cells, CS)[0] is False
    assert judge_claim(fails, good, CS)[0] is False and judge_claim(succ, good, CS)[0] is True
    # a claim about the depth ignores the parallel deviation
    assert judge_claim(_claim(kind="fails", methods=["g"], direction="normal"), off_par, CS)[0] is False
    assert judge_claim(_claim(kind="fails", methods=["g"], direction="parallel"), off_par, CS)[0] is True
    # a majority of seeds decides; every listed method must
    mixed = _cells(
        _seeds("g", [0.1, 0.1], dev=(0.5, 0.0))
        + _seeds("g", [0.1], dev=(0.0, 0.0))
        + _seeds("h", [0.1] * 3, dev=(0.0, 0.0))
    )
    assert judge_claim(fails, mixed, CS)[0] is True
    assert judge_claim(_claim(kind="fails", methods=["g", "h"], direction="both"), mixed, CS)[0] is False
    held, ours = judge_claim(fails, diverged, CS)
    assert "failed 3/3" in ours and "diverged 3" in ours


def test_task_outcome_and_plan_deviation():
    t = np.linspace(0, 1, 101)
    plan = np.column_stack([0.02 * t, 0.03 * t])
    x_hat = plan.copy()
    x_hat[:, 0] *= 0.85  # 15 % too shallow at the end
    x_hat[50, 1] += 0.0015  # a 1.5 mm excursion: 5 % of the 30 mm stroke
    dn, dp = plan_deviation(plan, x_hat)
    assert dn == pytest.approx(0.15) and dp == pytest.approx(0.05)
    tol = OutcomeTolerance(0.1, 0.1)
    assert not task_success("ok", dn, dp, tol) and task_success("ok", dn, dp, tol, "parallel")
    assert not task_success("diverged", 0.0, 0.0, tol)


def test_paper_tables_satisfy_the_papers_claims():
    """The claims file read on the paper's own Tables II and III: every ordering and similarity
    holds (the encodings and the tolerance say what the paper says)."""
    cs = load_claims(CLAIMS)
    for study in ("sculpt_interp", "sculpt_extrap"):
        s = OmegaConf.load(CONF_DIR / "study" / f"{study}.yaml")
        rows = [(k.replace("-", "").lower(), "ok", v[0], v[1], 0.0, 0.0) for k, v in s.params.paper.items()]
        cells = _cells(rows)
        claims = [c for c in cs.for_plan(s.scales_n[0], s.scales_p[0]) if c["kind"] in ("ordering", "similar")]
        assert claims
        for c in claims:
            held, ours = judge_claim(c, cells, cs)
            assert held is True, (c["text"], ours)


def test_claims_file_is_checked_and_its_plans_are_run():
    cs = load_claims(CLAIMS)
    assert cs.outcome.depth_tol > 0 and cs.similar.rtol > 0
    plans = set()
    for study in ("sculpt_interp", "sculpt_extrap", "sculpt_both", "sculpt_media"):
        s = OmegaConf.load(CONF_DIR / "study" / f"{study}.yaml")
        plans |= {(float(a), float(b)) for a in s.scales_n for b in s.scales_p}
    kinds = set()
    for c in cs.claims:
        assert c["plan"] in plans, c["text"]
        kinds.add(c["kind"])
    assert kinds == {"ordering", "similar", "fails", "succeeds"}
    assert any(c["kind"] == "fails" and c["methods"] == ["gwdl3"] and c["plan"] == (1.2, 1.0) for c in cs.claims)


def test_bad_claims_are_refused_naming_the_claim(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("claims:\n  - {text: 'x', plan: [1.0, 1.0], kind: fail, methods: [lr]}\n")
    with pytest.raises(ValueError, match="claim 0 .*'x'.*kind"):
        load_claims(f)
    f.write_text("claims:\n  - {text: 'y', plan: [1.0, 1.0], kind: similar, metric: E_n, methods: [lr]}\n")
    with pytest.raises(ValueError, match="at least two"):
        load_claims(f)
    f.write_text("outcome: {depth_tol: -1}\nclaims: []\n")
    with pytest.raises(ValueError, match="depth_tol"):
        load_claims(f)


# ----------------------------------------------------- the aggregate's inputs
def test_aggregate_reads_the_aligned_demos_of_the_studys_first_seed():
    from lfd.paths import aggregate_aligned_paths, study_cell_dirs

    cfg = _compose("task=sculpt", "study=sculpt_interp", "study.seeds=[3,4]")
    assert aggregate_aligned_paths(cfg) == ["results/aligned/sculpt/seed=3/aligned.npz"]
    cfg = _compose("task=sculpt", "study=sculpt_media", "study.seeds=[3,4]")
    assert aggregate_aligned_paths(cfg) == [
        "results/aligned/sculpt/seed=3/aligned.npz",
        "results/aligned/sculpt/medium=viscoelastic/seed=3/aligned.npz",
        "results/aligned/sculpt/medium=coupled_clay/seed=3/aligned.npz",
    ]
    cells = study_cell_dirs(cfg)
    assert len(cells) == 3 * 6 * 2
    assert str(cells[0][3]) == "results/sculpt_media/medium=clay,method=lr,seed=3"


@pytest.mark.workflow
def test_workflow_tracks_the_first_seeds_aligned_demos(tmp_path):
    """Snakemake declares the aligned demos the aggregate reads: seed 3's for study.seeds=[3, 4]."""
    from helpers import copy_repo, run_snakemake

    wd = copy_repo(tmp_path)
    r = run_snakemake(
        wd,
        "-n",
        "--config",
        'overrides=["budget=ci","study.seeds=[3,4]"]',
        "--",
        "results/ci/sculpt_interp/summary.csv",
    )
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    block = out[out.index("rule generalize_aggregate:") :]
    inputs = block[: block.index("\n    output:")]
    assert "results/ci/aligned/sculpt/seed=3/aligned.npz" in inputs
    assert "seed=0" not in inputs


def test_sculpt_media_on_the_ci_budget(ci_run):
    res = ci_run / "results/ci" / "sculpt_media"
    claims = pd.read_csv(res / "claims.csv")
    assert {"clay", "viscoelastic", "coupled_clay"} <= set(claims.columns)
    assert set(claims[["clay", "viscoelastic", "coupled_clay"]].to_numpy().ravel()) <= {"held", "not held"}
    assert set(claims.kind) == {"ordering", "similar", "fails", "succeeds"}
    s = pd.read_csv(res / "summary.csv")
    assert set(s.medium) == {"clay", "viscoelastic", "coupled_clay"} and len(s) == 3 * 6 * 2
    assert (res / "figure.png").stat().st_size > 0 and (res / "gwdl_range.csv").exists()
    md = (res / "sculpt_media.md").read_text()
    assert "Table I" in md and "Table II" in md and "Table III" in md and "s_av" in md
