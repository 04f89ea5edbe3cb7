"""The sculpting study report (lfd.experiments.sculpt_report) on small hand-made cells, and the
MLflow metric keys (lfd.tracking.metric_key): numbers and orders known by construction."""

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from lfd.claims import ClaimSet, OutcomeTolerance, SimilarTolerance
from lfd.experiments import sculpt_report as report
from lfd.tracking import metric_key

TOL = OutcomeTolerance(depth_tol=0.1, parallel_tol=0.1)
GWDL_HEADING = "## GWDL: the plan against the average demonstrated plan s_av (eq. 10, 12), mean over seeds"


def _cells(rows, medium="clay"):
    """Rows of (variant, label, token, seed, scale_n, scale_p, E_n, status, dev_n); E_p = 10 E_n."""
    df = pd.DataFrame(
        rows, columns=["variant", "label", "token", "seed", "scale_n", "scale_p", "E_n", "status", "dev_n"]
    )
    df["E_p"] = 10 * df.E_n
    df["dev_p"] = 0.0
    df["medium"] = medium
    df["plan_n_max_mm"] = np.nan
    return df


LR = ("method=lr", "LR", "lr")
G3 = ("method=gwdl,order=3", "GWDL-3", "gwdl3")


def _one_plan():
    """LR: E_n 1 and 3 (both done); GWDL-3: one seed diverged, the other E_n 4 (deviation 0.5: not done)."""
    return _cells(
        [
            (*LR, 0, 1.0, 1.0, 1.0, "ok", 0.01),
            (*LR, 1, 1.0, 1.0, 3.0, "ok", 0.02),
            (*G3, 0, 1.0, 1.0, np.nan, "diverged", np.nan),
            (*G3, 1, 1.0, 1.0, 4.0, "ok", 0.5),
        ]
    )


def _table_rows(md: str) -> dict[str, list[str]]:
    """A markdown table's body rows: first cell -> the others (stripped)."""
    rows = {}
    for ln in md.splitlines():
        if ln.startswith("|") and not set(ln) <= set("|:- "):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            rows[cells[0]] = cells[1:]
    return rows


# ------------------------------------------------------------------ the summary
def test_summary_means_sds_and_counts_over_seeds():
    s = report.summarize(report.mark_success(_one_plan(), TOL))
    assert list(s.label) == ["LR", "GWDL-3"]  # the order of the cells
    lr, g = s.iloc[0], s.iloc[1]
    assert lr.E_n_mean == pytest.approx(2.0) and lr.E_n_sd == pytest.approx(math.sqrt(2.0))
    assert lr.E_p_mean == pytest.approx(20.0)
    assert (lr.n_ok, lr.n_success, lr.n_seeds) == (2, 2, 2)
    assert g.E_n_mean == pytest.approx(4.0) and np.isnan(g.E_n_sd)  # a diverged seed has no error
    assert (g.n_ok, g.n_success, g.n_seeds) == (1, 0, 2)  # finished but 50 % too deep: not done


def test_plan_table_renders_the_means_in_the_labels_order():
    s = report.summarize(report.mark_success(_one_plan(), TOL))
    tab = report.plan_table(s, ["GWDL-3", "LR", "LWR"])
    assert list(tab.columns) == ["GWDL-3", "LR", "LWR"] and list(tab.index) == ["E_n", "E_p", "task done"]
    assert tab.loc["E_n", "LR"] == "2 ± 1.4"  # sqrt(2) to two digits
    assert tab.loc["E_p", "LR"] == "20 ± 14"
    assert tab.loc["E_n", "GWDL-3"] == "4 ± 0 (1/2 diverged)"
    assert tab.loc["task done", "LR"] == "2/2" and tab.loc["task done", "GWDL-3"] == "0/2"
    assert tab["LWR"].isna().all()  # a variant the study did not run stays empty


def test_a_plan_where_every_seed_diverged_reads_diverged():
    cells = _cells([(*LR, 0, 1.0, 1.0, np.nan, "diverged", np.nan), (*LR, 1, 1.0, 1.0, np.nan, "diverged", np.nan)])
    tab = report.plan_table(report.summarize(report.mark_success(cells, TOL)), ["LR"])
    assert tab.loc["E_n", "LR"] == "diverged (2/2 diverged)" and tab.loc["task done", "LR"] == "0/2"


def test_page_of_one_plan_has_the_title_our_table_and_the_papers():
    study = SimpleNamespace(
        paper="000 Table II",
        name="interp",
        seeds=[0, 1],
        scales_n=[1.0],
        scales_p=[1.0],
        params={"paper": {"LR": [0.5, 5.0], "GWDL-3": [0.25, 2.5]}},
    )
    s = report.summarize(report.mark_success(_one_plan(), TOL))
    lines = report.study_lines(study, s, ["LR", "GWDL-3"], TOL)
    assert lines[0] == "# 000 Table II: interp"
    md = "\n".join(lines)
    assert md.index("## Ours") < md.index("## Paper")
    assert "seeds [0, 1]" in md and "within 10 % of the plan's depth" in md
    ours = _table_rows(md[md.index("## Ours") : md.index("## Paper")])
    assert ours["E_n"] == ["2 ± 1.4", "4 ± 0 (1/2 diverged)"]
    paper = _table_rows(md[md.index("## Paper") :])
    assert [float(x) for x in paper["E_n"]] == [0.5, 0.25] and [float(x) for x in paper["E_p"]] == [5.0, 2.5]
    study.params = {}
    assert "## Paper" not in "\n".join(report.study_lines(study, s, ["LR", "GWDL-3"], TOL))


def _grid():
    """A 2 x 2 grid: LR has the lower E_n on three plans, GWDL-3 on (1.2, 1.1)."""
    rows = []
    for sn, sp, e_lr, e_g in ((0.8, 1.0, 1.0, 2.0), (0.8, 1.1, 3.0, 4.0), (1.2, 1.0, 5.0, 6.0), (1.2, 1.1, 9.0, 7.0)):
        for seed in (0, 1):
            rows += [(*LR, seed, sn, sp, e_lr, "ok", 0.0), (*G3, seed, sn, sp, e_g, "ok", 0.0)]
    return report.summarize(report.mark_success(_cells(rows), TOL))


def test_plans_won_counts_the_lowest_error_per_plan():
    won = report.plans_won(_grid())
    assert won.to_dict() == {"LR": 3, "GWDL-3": 1} and list(won.index) == ["LR", "GWDL-3"]


def test_sweep_page_averages_over_scale_p():
    study = SimpleNamespace(paper="000", name="sweep", seeds=[0, 1], scales_n=[0.8, 1.2], scales_p=[1.0, 1.1])
    md = "\n".join(report.study_lines(study, _grid(), ["LR", "GWDL-3"], TOL))
    e_n = md[md.index("## E_n, averaged") : md.index("## E_p, averaged")]
    rows = _table_rows(e_n)
    cols = rows.pop("scale_n")  # the header
    mean = {c: float(v) for c, v in zip(cols, rows["0.8"])}
    assert mean == {"LR": 2.0, "GWDL-3": 3.0}  # (1 + 3) / 2 and (2 + 4) / 2
    assert {c: float(v) for c, v in zip(cols, rows["1.2"])} == {"LR": 7.0, "GWDL-3": 6.5}
    won = _table_rows(md[md.index("## Lowest E_n") : md.index("## Task done")])
    assert won["LR"] == ["3"] and won["GWDL-3"] == ["1"]
    assert "(of 4)" in md  # 2 seeds x 2 values of scale_p per row of the task-done table


# ------------------------------------------------------------------ the claims
def _claimset(*claims):
    return ClaimSet(claims=tuple(claims), outcome=TOL, similar=SimilarTolerance(rtol=0.35, z=2.0))


def test_claims_are_judged_per_plan_and_medium():
    a = _one_plan()
    b = _one_plan().assign(medium="putty")
    b.loc[b.label == "LR", "E_n"] = [10.0, 12.0]  # here LR is worse than GWDL-3, which finishes both seeds
    b.loc[b.label == "GWDL-3", ["E_n", "status", "dev_n"]] = [[4.0, "ok", 0.0], [4.0, "ok", 0.0]]
    cells = report.mark_success(pd.concat([a, b], ignore_index=True), TOL)
    claim = {"text": "LR beats GWDL-3", "kind": "ordering", "metric": "E_n", "relation": "lr < gwdl3", "plan": (1, 1)}
    elsewhere = {**claim, "text": "another plan", "plan": (0.8, 1.0)}
    long = report.judge_claims(cells, _claimset(claim, elsewhere), ["clay", "putty"])
    assert list(long.medium) == ["clay", "putty"]  # the claim about a plan not run is left out
    assert set(long.plan) == {"scale_n=1, scale_p=1"} and set(long.paper) == {"lr < gwdl3"}
    wide = report.claims_per_medium(long, ["putty", "clay"])
    assert list(wide.columns) == ["claim", "kind", "metric", "plan", "paper", "putty", "clay"]
    # in clay a diverged seed ranks GWDL-3 after every finite error; in putty it is 4 against LR's 11
    assert wide.loc[0, "clay"] == "held" and wide.loc[0, "putty"] == "not held"
    page = report.claims_page(wide, "media", [0, 1], _claimset())
    assert page.startswith("# Claims of paper 000 per medium (media)")
    head = [ln for ln in page.splitlines() if ln.startswith("| claim")][0]
    assert [c.strip() for c in head.strip("|").split("|")] == ["claim", "kind", "paper", "putty", "clay"]
    assert _table_rows(page)["LR beats GWDL-3"] == ["ordering", "lr < gwdl3", "not held", "held"]


def test_no_claims_no_claims_section():
    assert report.claims_lines(pd.DataFrame()) == []
    claims = pd.DataFrame([{"claim": "c", "kind": "k", "metric": "E_n", "paper": "p", "ours": "o", "held": "held"}])
    lines = report.claims_lines(claims)
    assert lines[1] == "## Claims of the paper" and _table_rows(lines[3])["c"] == ["k", "E_n", "p", "o", "held"]


# ----------------------------------------------------------- GWDL diagnostics
def _gwdl_cells():
    df = pd.concat(
        [_one_plan(), _one_plan().assign(medium="putty", scale_n=0.8)],
        ignore_index=True,
    )
    g = df.token == "gwdl3"
    df.loc[g, "plan_n_max_mm"] = [10.0, 14.0, 8.0, 8.0]
    df.loc[g, "sav_n_max_mm"] = 6.0
    df.loc[g, "beyond_n"] = [0.25, 0.75, 0.0, 0.5]
    return df


def test_gwdl_table_is_the_mean_over_seeds_of_the_gwdl_cells():
    gw = report.gwdl_table(_gwdl_cells())
    assert len(gw) == 2 and list(gw.medium) == ["clay", "putty"]  # one row per medium and plan, LR none
    first = gw.iloc[0]
    assert first["plan depth max [mm]"] == pytest.approx(12.0)
    assert first["plan / s_av depth"] == pytest.approx(2.0)
    assert first["plan samples deeper than s_av [%]"] == pytest.approx(50.0)
    assert gw.iloc[1]["plan / s_av depth"] == pytest.approx(8.0 / 6.0)
    assert "medium" not in report.gwdl_table(_gwdl_cells(), per_medium=False)
    assert report.gwdl_table(_one_plan()).empty and report.gwdl_lines(pd.DataFrame()) == []


def test_the_gwdl_section_appears_once_on_each_page():
    cells = _gwdl_cells()
    gw_lines = report.gwdl_lines(report.gwdl_table(cells))
    study = SimpleNamespace(paper="000", name="media")
    intro = report.media_intro(["clay", "putty"], [0, 1], TOL)
    table_lines = ["", "## Table II", "", "| x |", *gw_lines]
    for page in (
        report.media_page(study, intro, ["", "## Claims"], table_lines),
        report.tables_page(study, intro, table_lines),
    ):
        assert page.count("## GWDL") == 1 and GWDL_HEADING in page
        body = page[page.index(GWDL_HEADING) :]
        assert list(_table_rows(body))[1:] == ["clay", "putty"]  # under its header, a row per medium and plan
    assert "## Claims" not in report.tables_page(study, intro, table_lines)


# ------------------------------------------------------------ a study over media
def test_table1_mean_and_sd_over_seeds_of_lr():
    mse = pd.DataFrame(
        [
            ("clay", "method=lr", "normal", "Demo1", 1.0),
            ("clay", "method=lr", "normal", "Demo1", 2.0),
            ("clay", "method=lr", "parallel", "Demo1", 4.0),
            ("clay", "method=lwr", "normal", "Demo1", 9.0),
        ],
        columns=["medium", "variant", "direction", "demo", "mse_N2"],
    )
    t1 = report.table1(mse)
    row = t1[(t1.variant == "method=lr") & (t1.direction == "normal")].iloc[0]
    assert (row["mean"], row["n_seeds"]) == (1.5, 2) and row["sd"] == pytest.approx(math.sqrt(0.5))
    assert t1[(t1.variant == "method=lr") & (t1.direction == "parallel")].iloc[0]["sd"] == 0.0  # one seed
    rows = _table_rows("\n".join(report.table1_lines(t1, ["clay"], {"normal": [0.1], "parallel": [0.2]})))
    assert rows["clay: normal"] == ["1.5 ± 0.71"] and rows["clay: parallel"] == ["4 ± 0"]
    assert rows["normal"] == ["0.1"] and rows["parallel"] == ["0.2"]  # the paper's
    assert report.table1_lines(t1[t1.variant != "method=lr"], ["clay"]) == []


def test_plan_tables_stack_the_media():
    cells = pd.concat([_one_plan(), _one_plan().assign(medium="putty")], ignore_index=True)
    s = report.summarize(report.mark_success(cells, TOL))
    lines = report.plan_tables_lines("Table II", (1.0, 1.0), s, ["putty", "clay"], ["LR", "GWDL-3"], {"LR": [1, 2]})
    assert lines[1] == "## Table II (scale_n = 1, scale_p = 1) [m^2]"
    rows = _table_rows("\n".join(lines))
    assert list(rows)[1:4] == ["putty: E_n", "putty: E_p", "putty: task done"]
    assert rows["clay: E_n"] == ["2 ± 1.4", "4 ± 0 (1/2 diverged)"]
    assert "Paper 000, Table II:" in lines


def test_media_tables_default_to_every_plan_and_refuse_one_off_the_grid():
    study = SimpleNamespace(scales_n=[1.2, 0.8], scales_p=[1.0], params={})
    assert report.media_tables(study) == {"plan sn0.8 sp1": (0.8, 1.0), "plan sn1.2 sp1": (1.2, 1.0)}
    study.params = {"tables": {"Table III": [1.2, 1.0]}}
    assert report.media_tables(study) == {"Table III": (1.2, 1.0)}
    study.params = {"tables": {"Table IV": [1.5, 1.0]}}
    with pytest.raises(ValueError, match="study.params.tables.Table IV"):
        report.media_tables(study)


def test_plan_executions_leave_out_the_variants_that_diverged():
    t = np.linspace(0.0, 1.0, 5)
    x_ref = np.c_[0.01 * t, 0.02 * t]

    def run(status):
        arrs = {
            "t_s": t,
            "x_ref_m": x_ref,
            "scales": np.array([[0.8, 1.0], [1.2, 1.1]]),
            "f_pred_N": np.ones((2, 5, 2)),
            "x_hat_m": np.zeros((2, 5, 2)),
        }
        return arrs, {"status": status}

    plan, execs = report.plan_executions({"LR": run(["ok", "ok"]), "GWDL-3": run(["ok", "diverged"])}, 1)
    assert list(execs) == ["LR"]
    np.testing.assert_allclose(plan.x, x_ref * [1.2, 1.1])
    assert (plan.scale_n, plan.scale_p) == (1.2, 1.1)
    assert report.plan_executions({"GWDL-3": run(["ok", "diverged"])}, 1) is None


# ------------------------------------------------------------------ metric keys
def test_metric_key_examples():
    assert metric_key("E_n_mean", "GWDL-3", sn=0.8, sp=1.0) == "E_n_mean.GWDL-3.sn0.8.sp1"
    assert (
        metric_key("E_p_mean", "clay", "LR", sn=np.float64(1.2), sp=np.float64(1.1)) == "E_p_mean.clay.LR.sn1.2.sp1.1"
    )
    assert metric_key("claims_held", "coupled_clay") == "claims_held.coupled_clay"
    assert metric_key("tighten.loop_diameter_m", "length_m=1.6", "method=ours,sigma=0.1") == (
        "tighten.loop_diameter_m.length_m_1.6.method_ours_sigma_0.1"
    )
    assert metric_key("a b/c-d_e.f") == "a b/c-d_e.f"  # MLflow's own characters stay


@pytest.mark.parametrize(
    "parts", [("E_n_mean", "GWDL-3"), ("erase.erased_fraction", "default", "method=ours,wp=0.01"), ("x", "ü+é")]
)
def test_metric_key_round_trips_and_mlflow_takes_it(parts):
    key = metric_key(*parts, sn=0.8)
    assert metric_key(key) == key  # a key is its own key
    assert key.endswith(".sn0.8")  # the scale comes last, as :g writes it
    assert len(key) == len(".".join([*parts, "sn0.8"]))  # one character for one
    validation = pytest.importorskip("mlflow.utils.validation")
    validation._validate_metric_name(key)  # raises on a character MLflow refuses
    with pytest.raises(Exception, match="[Ii]nvalid|name"):
        validation._validate_metric_name(".".join(parts) + ",=")  # why the key is needed
