"""End to end: the Snakemake workflow on the `ci` profile, in a copy of the repo."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from helpers import copy_repo, mlflow_runs, run_snakemake

pytestmark = pytest.mark.workflow


def _job_lines(out: str) -> list[str]:
    return sorted(
        ln.strip() for ln in out.splitlines() if ln.strip().startswith(("input:", "output:", "Shell command:"))
    )


def test_dry_run_lists_the_chain(tmp_path):
    wd = copy_repo(tmp_path)
    r = run_snakemake(wd, "-n", "-p")
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout + r.stderr
    for rule in ("tracking_init", "synth_sculpt", "align_sculpt", "table1_cell", "table1_aggregate"):
        assert rule in out
    # the compose workers, ended by their pool's SIGTERM, die quietly (not by lfd_stop's handler)
    assert "while Snakemake read the workflow" not in out
    # the second DAG is built from the composed configs cached in .snakemake/lfd-compose: same jobs
    assert list((wd / ".snakemake/lfd-compose").glob("*/*.pkl"))
    again = run_snakemake(wd, "-n", "-p")
    assert again.returncode == 0, again.stderr[-3000:]
    assert _job_lines(again.stdout + again.stderr) == _job_lines(out)


def test_sweep_variants_get_their_own_cells(tmp_path):
    """A method variant with parameters (method=ours,sigma=0.1) runs in, and names, its own cell."""
    wd = copy_repo(tmp_path)
    r = run_snakemake(
        wd, "-n", "-p", "--config", 'overrides=["budget=full"]', "--", "results/rope_sigma_sweep/summary.csv"
    )
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert "results/rope_sigma_sweep/length_m=1.6,method=ours,sigma=0.1,seed=0/results.csv" in out
    assert "method.params.sigma=0.1" in out and "method.variant='method=ours,sigma=0.1'" in out


def test_table1_is_produced_and_finite(ci_run):
    t = pd.read_csv(ci_run / "results/ci/sculpt_table1/table1.csv")
    assert set(t.direction) == {"normal", "parallel"} and len(t) == 6
    assert np.all(np.isfinite(t["mean"])) and np.all(t["mean"] > 0)
    cell = pd.read_csv(ci_run / "results/ci/sculpt_table1/method=lr,seed=0/table1.csv", index_col=0)
    assert cell.shape == (2, 3) and np.all(np.isfinite(cell.to_numpy()))
    for f in ("fig3.png", "table1.md", "metrics.json"):
        assert (ci_run / "results/ci/sculpt_table1/method=lr,seed=0" / f).stat().st_size > 0
    assert (ci_run / "results/ci/demos/sculpt/seed=0/demos.png").exists()
    assert (ci_run / "results/ci/aligned/sculpt/seed=0/aligned.png").exists()


def test_generalisation_studies_are_produced(ci_run):
    res = ci_run / "results/ci"
    for study, table in (("sculpt_interp", "table2"), ("sculpt_extrap", "table3"), ("sculpt_both", "table_both")):
        t = pd.read_csv(res / study / f"{table}.csv")
        assert len(t) == 6  # LR, LWR, LWPR, GWDL-1..3
        ok = t[t.n_ok > 0]
        assert np.all(np.isfinite(ok[["E_n_mean", "E_p_mean"]].to_numpy()))
        md = (res / study / f"{table}.md").read_text()
        assert "## Ours" in md
        assert (res / study / f"{table}_fig.png").stat().st_size > 0
        claims = pd.read_csv(res / study / "claims.csv")
        assert set(claims.held) <= {"held", "not held"} and len(claims) >= 1
    assert "## Paper" in (res / "sculpt_interp/table2.md").read_text()
    for e in ("E_n", "E_p"):
        assert (res / f"sculpt_sweep/heatmap_{e}.png").exists()
    sweep = pd.read_csv(res / "sculpt_sweep/summary.csv")
    assert len(sweep) == 2 * 2 * 2  # ci variants (LR, GWDL-1) x ci grid
    chosen = json.loads((res / "policies/sculpt/method=lwr,seed=0/chosen.json").read_text())
    assert "bandwidth" in chosen["chosen"]["normal"]  # chosen by CV on the training demos


def _cell_runs(db: Path, experiment: str) -> int:
    return len(mlflow_runs(db, experiment, "tags.`lfd.role` = 'cell' and attributes.status = 'FINISHED'"))


def test_deformable_study_is_produced(ci_run):
    """The ci budget runs the whiteboard study end to end: synth -> warp -> execute x 5 -> aggregate."""
    res = ci_run / "results/ci"
    w = pd.read_csv(res / "whiteboard_erase/summary.csv").set_index("variant")
    assert set(w.index) == {
        "method=ours",
        "method=force_default_gains",
        "method=kinematic",
        "method=teacher",
        "method=gmr",
    }
    # kinematic-only commands no force (whether it erases is the study's finding, not a test: on the
    # Pandas its replay of positions recorded while pressing still presses the eraser)
    kin = np.load(res / "whiteboard_erase/default,method=kinematic,seed=0/plan.npz")
    assert np.all(kin["erase.force_N"] == 0.0)
    for v in w.index:
        assert 0.0 <= w.loc[v, "erase.erased_fraction.mean"] <= 1.0
    assert w.loc["method=ours", "erase.erased_fraction.mean"] > 0.3
    assert "## Claims of the paper" in (res / "whiteboard_erase/whiteboard.md").read_text()
    for f in ("warped_demos.png", "gains.png"):
        assert (res / "whiteboard_erase" / f).stat().st_size > 0
    assert (res / "whiteboard_erase/default,method=ours,seed=0/erase_before_after.png").exists()
    assert _cell_runs(res / "mlflow.db", "whiteboard_erase") == 5
    assert "whiteboard_erase" in (res / "REPORT.md").read_text()


@pytest.mark.slow
def test_rope_table1_on_the_ci_budget(tmp_path):
    """Table I of paper 001 on one rope length (160 cm), one seed, 3 demos: about 10 min on 2 cores."""
    wd = copy_repo(tmp_path)
    r = run_snakemake(wd, "--config", 'overrides=["budget=ci","budget.studies=[rope_tighten]"]', timeout=3600)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    res = wd / "results/ci"
    t = pd.read_csv(res / "rope_tighten/summary.csv")
    assert list(t.scene) == ["length_m=1.6"] * 5
    assert set(t.variant) == {
        "method=ours",
        "method=force_default_gains",
        "method=kinematic",
        "method=teacher",
        "method=gmr",
    }
    ours = t[t.variant == "method=ours"].iloc[0]
    # the learned plan runs and tightens the knot (the 160 cm test rope starts with a larger loop
    # than the 130 cm demo ropes, its extra length in the knot)
    cell = pd.read_csv(res / "rope_tighten/length_m=1.6,method=ours,seed=0/results.csv").iloc[0]
    assert ours["tighten.n_ok"] == 1
    assert 0.0 <= ours["tighten.loop_diameter_m.mean"] < cell["initial_loop_diameter_m"]
    md = (res / "rope_tighten/table1.md").read_text()
    assert "## Paper [cm]" in md and "## Claims of the paper" in md
    assert "## Learned gains in the force-driven window" in md
    for f in ("warped_demos.png", "gains.png", "figure.png"):
        assert (res / "rope_tighten" / f).stat().st_size > 0
    assert (res / "rope_tighten/length_m=1.6,method=ours,seed=0/tighten_before_after.png").exists()
    assert _cell_runs(res / "mlflow.db", "rope_tighten") == 5


def test_mlflow_holds_one_finished_run_per_cell(ci_run):
    from mlflow import MlflowClient

    db = ci_run / "results/ci/mlflow.db"
    runs = mlflow_runs(db, "sculpt_table1", "tags.`lfd.cell` = 'method=lr,seed=0'")
    assert [r.info.status for r in runs] == ["FINISHED"]
    metrics = runs[0].data.metrics
    assert "mse_normal_Demo1" in metrics and np.isfinite(metrics["mse_normal_Demo1"])
    exps = {e.name for e in MlflowClient(f"sqlite:///{db}").search_experiments()}
    assert {"sculpt_table1", "sculpt_interp", "sculpt_extrap", "sculpt_both", "sculpt_sweep"} <= exps
    assert _cell_runs(db, "sculpt_interp") == 6
    cell_metrics = json.loads((ci_run / "results/ci/sculpt_table1/method=lr,seed=0/metrics.json").read_text())[
        "metrics"
    ]
    assert metrics["mse_normal_Demo1"] == pytest.approx(cell_metrics["mse_normal_Demo1"])


def _snapshot(wd):
    files = {p: p.stat().st_mtime_ns for p in (wd / "results/ci").rglob("*") if p.is_file()}
    n_runs = len(mlflow_runs(wd / "results/ci/mlflow.db", deleted=True))
    return files, n_runs


def _dry_run_with_edited(wd, rel):
    """Snakemake's dry-run output after appending a comment to the file ``rel`` (restored after)."""
    f = wd / rel
    text = f.read_text()
    f.write_text(text + "\n# edited by the test\n")
    try:
        r = run_snakemake(wd, "-n")
        return r.stdout + r.stderr
    finally:
        f.write_text(text)


def test_second_run_is_a_noop_and_group_edit_reruns_only_dependents(ci_run):
    r = run_snakemake(ci_run, "-n")
    assert r.returncode == 0
    assert "Nothing to be done" in r.stdout + r.stderr
    before = _snapshot(ci_run)
    r = run_snakemake(ci_run)  # a real second run: no new MLflow runs, no rewritten files
    assert r.returncode == 0 and "Nothing to be done" in r.stdout + r.stderr
    assert _snapshot(ci_run) == before
    # editing the method group file reruns the policy cells, not synthesis or DTW
    out = _dry_run_with_edited(ci_run, "conf/method/lr.yaml")
    assert "table1_cell" in out and "table1_aggregate" in out
    assert "synth_sculpt" not in out and "align_sculpt" not in out
    # editing a study file reruns that study's cells in the same invocation, and not the MLflow
    # set-up (whose rerun would hide the cells' edited input from Snakemake until a second run)
    out = _dry_run_with_edited(ci_run, "conf/study/whiteboard_erase.yaml")
    assert "execute_whiteboard_erase" in out and "aggregate_deformable" in out, out[-3000:]
    assert "tracking_init" not in out
    # a deformable cell depends on its own task's module: a towel edit leaves the whiteboard alone,
    # a whiteboard edit resynthesises its demos and reruns its cells
    out = _dry_run_with_edited(ci_run, "lfd/sim/towel.py")
    assert "Nothing to be done" in out, out[-3000:]
    out = _dry_run_with_edited(ci_run, "lfd/sim/whiteboard.py")
    assert "synth_whiteboard" in out and "execute_whiteboard_erase" in out, out[-3000:]
