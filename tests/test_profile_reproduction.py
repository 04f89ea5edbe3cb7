"""workflow/scripts/profile_reproduction.py on synthetic Snakemake benchmark files of known times."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path, PurePosixPath

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "workflow" / "scripts" / "profile_reproduction.py"
spec = importlib.util.spec_from_file_location("profile_reproduction", SCRIPT)
prof = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = prof  # dataclasses look their module up
spec.loader.exec_module(prof)

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time"


def _tsv(path: Path, wall: float, cpu: float | str) -> None:
    """One row in Snakemake's exact benchmark format."""
    path.parent.mkdir(parents=True, exist_ok=True)
    s = int(wall)
    hms = f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
    cpu_s = cpu if isinstance(cpu, str) else f"{cpu:.2f}"
    path.write_text(f"{HEADER}\n{wall:.2f}\t{hms}\t300.00\t1400.00\t200.00\t250.00\t0.10\t0.50\t80.00\t{cpu_s}\n")


# (relative path, wall s, CPU s)
JOBS = [
    ("synth/rope/tighten,seed=0.tsv", 60.0, 50.0),
    ("synth/rope/tighten,seed=1.tsv", 40.0, 30.0),
    ("warp/rope/length_m=1.3,seed=0/tighten.tsv", 12.0, 10.0),
    ("warp/rope/length_m=1.6,seed=0/tighten.tsv", 8.0, 6.0),
    ("rope_tighten/length_m=1.3,method=ours,seed=0.tsv", 30.0, 25.0),
    ("rope_tighten/length_m=1.6,method=kinematic,seed=0.tsv", 20.0, 15.0),
    ("rope_tighten/aggregate.tsv", 5.0, 4.0),
    ("synth/sculpt/seed=0.tsv", 6.0, 3.0),
    ("synth/sculpt/medium=clay/seed=0.tsv", 5.0, 2.0),
    ("align/sculpt/seed=0.tsv", 3.0, 2.5),
    ("fit_policy/method=lr,seed=0.tsv", 2.0, 1.5),
    ("sculpt_interp/method=lr,seed=0.tsv", 8.0, 6.0),
    ("sculpt_interp/aggregate.tsv", 4.0, 3.0),
    ("tracking_init.tsv", 10.0, 3.0),
]
TASKS = {"rope_tighten": "rope"}


@pytest.fixture
def results(tmp_path):
    for rel, w, c in JOBS:
        _tsv(tmp_path / "benchmarks" / rel, w, c)
    return tmp_path


def _rows(jobs, by, overhead):
    return {r.label: r for r in prof.summarize(jobs, overhead, by)}


def test_classification():
    c = lambda p: prof.classify(PurePosixPath(p), TASKS)[:2]  # noqa: E731
    assert c("synth/towel/fold,seed=3.tsv") == ("shared:towel", "synth")
    assert c("warp/towel/width_m=0.68,height_m=0.42,seed=0/fold.tsv") == ("shared:towel", "warp")
    assert c("synth/sculpt/medium=viscoelastic/seed=0.tsv") == ("shared:sculpt", "synth")
    assert c("fit_policy/medium=clay/method=gwdl,order=3,seed=0.tsv") == ("shared:sculpt", "fit")
    assert c("rope_tighten/length_m=1.3,method=ours,seed=0.tsv") == ("rope_tighten", "execute")
    assert c("cells/rope/seed=2.tsv") == ("shared:rope", "execute")  # execute_shared_rope
    assert c("cells/rope_1/seed=7.tsv") == ("shared:rope", "execute")  # a second group of seeds
    assert c("sculpt_table1/method=lr,seed=0.tsv") == ("sculpt_table1", "table1")
    assert c("sculpt_media/medium=clay,method=lr,seed=0.tsv") == ("sculpt_media", "generalize")
    assert c("towel_flatten/aggregate.tsv") == ("towel_flatten", "aggregate")
    assert c("tracking_init.tsv") == ("workflow", "init-tracking")
    assert c("report.tsv") == ("workflow", "report")


def test_stage_sums_and_overhead_share(results):
    jobs = prof.collect(results, TASKS)
    assert len(jobs) == len(JOBS)
    oh = prof.Overhead(2.0, 2.0)
    st = _rows(jobs, ("stage",), oh)
    assert st[("synth",)].n == 4
    assert st[("synth",)].wall_s == pytest.approx(111.0)
    assert st[("synth",)].cpu_s == pytest.approx(85.0)
    assert st[("warp",)].cpu_s == pytest.approx(16.0)
    assert st[("execute",)].wall_s == pytest.approx(50.0)
    # overhead share = n_jobs x per-job overhead / CPU time
    assert st[("execute",)].share_cpu == pytest.approx(2 * 2.0 / 40.0)
    assert st[("warp",)].share_cpu == pytest.approx(2 * 2.0 / 16.0)
    assert st[("aggregate",)].share_wall == pytest.approx(2 * 2.0 / 9.0)
    ss = _rows(jobs, ("study", "stage"), oh)
    assert ss[("rope_tighten", "execute")].cpu_s == pytest.approx(40.0)
    assert ss[("shared:rope", "synth")].n == 2
    assert ss[("shared:sculpt", "synth")].n == 2


def test_main_no_measure_prints_totals(results, capsys, tmp_path):
    out = tmp_path / "profile.md"
    assert prof.main(["--results", str(results), "--no-measure", "--overhead-s", "1.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert out.read_text() == text
    total_cpu = sum(c for _, _, c in JOBS)
    n = len(JOBS)
    assert f"CPU time, sum over jobs: {total_cpu:.0f} s" in text
    assert f"= {100 * n * 1.5 / total_cpu:.1f} % of CPU time" in text
    assert "| execute " in text and "| shared:rope " in text
    assert "assumed 1.5 s wall and 1.5 s CPU per job" in text


def test_critical_path_bound(results):
    jobs = prof.collect(results, TASKS)
    cp = prof.critical_path(jobs, cores=2)
    # rope_tighten: longest synth 60 + warp 12 + execute 30 + aggregate 5
    assert cp["chains"]["rope_tighten"]["total_s"] == pytest.approx(107.0)
    # sculpt_interp: synth 6 + align 3 + fit 2 + cell 8 + aggregate 4
    assert cp["chains"]["sculpt_interp"]["total_s"] == pytest.approx(23.0)
    assert cp["chain_study"] == "rope_tighten" and cp["chain_s"] == pytest.approx(107.0)
    total_cpu = sum(c for _, _, c in JOBS)
    assert cp["cpu_bound_s"] == pytest.approx(total_cpu / 2)
    assert cp["bound_s"] == pytest.approx(max(total_cpu / 2, 107.0))
    # on many cores the chain bounds the wall time
    assert prof.critical_path(jobs, cores=16)["bound_s"] == pytest.approx(107.0)
    # the report waits for every aggregate
    _tsv(results / "benchmarks" / "report.tsv", 7.0, 5.0)
    assert prof.critical_path(prof.collect(results, TASKS), cores=16)["bound_s"] == pytest.approx(114.0)


def test_na_cpu_time_is_left_out(results):
    _tsv(results / "benchmarks" / "rope_tighten" / "length_m=2.0,method=ours,seed=0.tsv", 1.0, "NA")
    jobs = prof.collect(results, TASKS)
    r = _rows(jobs, ("stage",), prof.Overhead(2.0, 2.0))[("execute",)]
    assert r.n == 3 and r.n_cpu_na == 1
    assert r.cpu_s == pytest.approx(40.0) and r.share_cpu == pytest.approx(4.0 / 40.0)
    assert not math.isnan(r.wall_s)


def test_empty_results_dir_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "benchmarks").mkdir()
    assert prof.main(["--results", str(tmp_path), "--no-measure", "--overhead-s", "1"]) == 1
    err = capsys.readouterr().err
    assert "no benchmark files under" in err and str(tmp_path / "benchmarks") in err
    assert "Snakemake writes one per job" in err
    # a missing results directory too
    assert prof.main(["--results", str(tmp_path / "nope"), "--no-measure", "--overhead-s", "1"]) == 1
    assert "no benchmark files under" in capsys.readouterr().err


def test_no_measure_needs_overhead(results):
    with pytest.raises(SystemExit):
        prof.main(["--results", str(results), "--no-measure"])


def test_a_batch_job_counts_its_cells_and_its_own_cpu(tmp_path):
    """A `python -m lfd batch` job: cells and CPU come from the summary line of its log (Snakemake's
    sampled cpu_time undercounts); its overhead is one start-up plus one composition per further cell."""
    _tsv(tmp_path / "benchmarks/rope_tighten/seed=0.tsv", 100.0, 60.0)
    log = tmp_path / "logs/rope_tighten/seed=0.log"
    log.parent.mkdir(parents=True)
    log.write_text(
        "[2026-12-15 06:00:00,000][lfd][INFO] - batch execute: cell 1/9: ...\n"
        "[2026-12-15 06:01:40,000][lfd][INFO] - batch execute: 9 cells, 9 done, 98.5 s wall, 90.0 s CPU\n"
    )
    _tsv(tmp_path / "benchmarks/rope_tighten/aggregate.tsv", 5.0, 4.0)  # no log: Snakemake's numbers
    jobs = {j.path: j for j in prof.collect(tmp_path, TASKS)}
    b = jobs["rope_tighten/seed=0.tsv"]
    assert (b.stage, b.n_cells, b.cpu_s, b.wall_s) == ("execute", 9, 90.0, 100.0)
    assert (jobs["rope_tighten/aggregate.tsv"].n_cells, jobs["rope_tighten/aggregate.tsv"].cpu_s) == (1, 4.0)
    o = prof.Overhead(2.0, 2.5, compose_wall_s=0.4, compose_cpu_s=0.5)
    assert prof._overhead_of(b, o).cpu_s == pytest.approx(2.5 + 8 * 0.5)
    assert prof._overhead_of(jobs["rope_tighten/aggregate.tsv"], o).cpu_s == 2.5
    row = _rows(list(jobs.values()), ("study",), o)[("rope_tighten",)]
    assert row.cpu_s == pytest.approx(94.0) and row.overhead_cpu_s == pytest.approx(6.5 + 2.5)


def test_the_summary_names_the_runs_elapsed_time(tmp_path):
    """The README's run-time table: Snakemake's Elapsed time of the newest finished run, jobs, CPU, overhead."""
    _tsv(tmp_path / "results/benchmarks/rope_tighten/seed=0.tsv", 100.0, 60.0)
    logs = tmp_path / ".snakemake/log"
    logs.mkdir(parents=True)
    (logs / "2026-12-15T064736.snakemake.log").write_text(
        "Building DAG of jobs...\n199 of 199 steps (100%) done\n"
        "lfd: Snakemake's own process used 95.4 s of CPU\n"
        "Complete log: ...\nElapsed time: 0:52:07.3\n"
    )
    (logs / "2026-12-15T090000.snakemake.log").write_text("Building DAG of jobs...\n")  # a run that did not finish
    log = prof.latest_run_log(tmp_path / "results")
    assert log.name == "2026-12-15T064736.snakemake.log"
    assert prof.snakemake_elapsed(log) == pytest.approx(52 * 60 + 7.3)
    jobs = prof.collect(tmp_path / "results", TASKS)
    assert prof.snakemake_own_cpu(log) == pytest.approx(95.4)
    text = prof.summary(
        jobs,
        prof.Overhead(2.0, 2.0),
        prof.critical_path(jobs, 2),
        prof.snakemake_elapsed(log),
        log,
        prof.snakemake_own_cpu(log),
    )
    assert "| Snakemake's `Elapsed time` | 0:52:07" in text
    assert "| CPU time of Snakemake's own process (the scheduler) | 0:01:35 |" in text
    assert "| jobs | 1 |" in text and "3.3 % of the CPU time" in text


def _metrics(d: Path, identity: str) -> None:
    d.mkdir(parents=True, exist_ok=True)
    (d / "metrics.json").write_text(json.dumps({"cell_identity": identity, "metrics": {}}))


def test_sharing_counts_each_study_copy_beyond_the_first_as_saved(tmp_path):
    """Two shared cells of one job (60 s CPU, 30 s each): one held by three studies (2 x 30 s saved),
    one by a single study (nothing saved); a study cell with another identity is no copy. A cell of a
    second seed group's job (10 s CPU) held by two studies saves 10 s."""
    _tsv(tmp_path / "benchmarks/cells/rope/seed=0.tsv", 70.0, 60.0)
    _metrics(tmp_path / "cells/rope/length_m=1.6,method=ours,seed=0,id=aaaa1111", "A")
    _metrics(tmp_path / "cells/rope/length_m=1.6,method=gmr,seed=0,id=bbbb2222", "B")
    for study in ("rope_tighten", "rope_gain_prior", "rope_prior_sweep"):
        _metrics(tmp_path / study / "length_m=1.6,method=ours,seed=0", "A")
    _metrics(tmp_path / "rope_tighten/length_m=1.6,method=gmr,seed=0", "B")
    _metrics(tmp_path / "rope_gain_prior/length_m=1.6,method=gmr,seed=0", "B-other-config")
    # a second group of the task's seeds (execute_shared_rope_1): its job is cells/rope_1/, its cells under cells/rope/
    _tsv(tmp_path / "benchmarks/cells/rope_1/seed=3.tsv", 20.0, 10.0)
    _metrics(tmp_path / "cells/rope/length_m=1.6,method=ours,seed=3,id=cccc3333", "C")
    for study in ("rope_tighten", "rope_gain_prior"):
        _metrics(tmp_path / study / "length_m=1.6,method=ours,seed=3", "C")
    jobs = prof.collect(tmp_path, TASKS)
    sh = prof.sharing_saved(tmp_path, jobs)
    assert (sh.cells, sh.copies, sh.cpu_s, sh.saved_cpu_s) == (3, 6, 70.0, 70.0)
    text = prof.summary(jobs, prof.Overhead(1.0, 1.0), prof.critical_path(jobs, 2), None, None, None, sh)
    assert "| CPU time saved by computing 3 shared cells once (6 study copies) | 0:01:10 |" in text


def test_no_shared_cells_no_sharing_line(results):
    assert prof.sharing_saved(results, prof.collect(results, TASKS)) is None
