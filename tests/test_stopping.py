"""Stopping and concurrent runs: file modes follow the umask, a stopped stage leaves no RUNNING
MLflow run, a second process on one output refuses, a rerun leaves one artifact folder, and a
SIGINT to Snakemake stops its jobs (docs/development.md, "Stopping and concurrent runs")."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import copy_repo, mlflow_runs

REPO = Path(__file__).resolve().parents[1]


def _env(**extra):
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")  # this checkout's lfd
    env.update(extra)
    return env


# ------------------------------------------------------------------------------ file modes
@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600)])
def test_result_files_get_the_mode_the_umask_gives(tmp_path, umask, mode):
    """POSIX open(2): a new file's mode is 0666 & ~umask; the atomic writers (temp file + rename)
    must end with that mode, not mkstemp's 0600."""
    from lfd.data import Demo, atomic_write_text, save_arrays, save_demo

    t = np.arange(20) * 1e-3
    z = np.zeros((20, 2))
    old = os.umask(umask)
    try:
        files = [
            save_demo(
                tmp_path / "demo.npz", Demo("sculpt", {"t_s": t, "x_m": z, "xd_m_s": z, "xdd_m_s2": z, "f_N": z})
            ),
            save_arrays(tmp_path / "arrays.npz", {"a": z}),
        ]
        atomic_write_text(tmp_path / "table.csv", "a,b\n1,2\n")
        files.append(tmp_path / "table.csv")
    finally:
        os.umask(old)
    assert {f.name: oct(f.stat().st_mode & 0o777) for f in files} == {f.name: oct(mode) for f in files}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arrays.npz", "demo.npz", "table.csv"]  # no temp file left


# ------------------------------------------------------------------------------- stopping
_OPEN_RUN = """
import sys, time
from types import SimpleNamespace
from lfd import jobcontrol, tracking
jobcontrol.install_stop_handlers()
t = SimpleNamespace(enabled=True, tracking_uri=sys.argv[1], artifact_dir=sys.argv[2], git_rev="test")
try:
    with tracking.cell_run(t, "s", "s", "c", {"p": 1}, "h"):
        print("open", flush=True)
        time.sleep(120)
except jobcontrol.Stopped as exc:
    sys.exit(exc.exit_code)
"""


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT"])
def test_a_stopped_stage_ends_its_mlflow_run_killed(tmp_path, how):
    """A stop signal unwinds the stage: its open MLflow run ends KILLED (not RUNNING, not FAILED)
    and it exits 128 + the signal number."""
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    p = subprocess.Popen(
        [sys.executable, "-c", _OPEN_RUN, uri, str(tmp_path / "art")],
        cwd=tmp_path,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert p.stdout.readline().strip() == "open", p.stderr.read()
        p.send_signal(getattr(signal, how))
        rc = p.wait(timeout=30)
    finally:
        p.kill()
    assert rc == 128 + getattr(signal, how)
    runs = mlflow_runs(tmp_path / "mlflow.db", "s", deleted=True)
    assert [r.info.status for r in runs] == ["KILLED"]


def test_a_second_lock_holder_is_refused_with_the_first_ones_pid(tmp_path):
    """fcntl.flock is exclusive between processes; the refusal names the holder and creates nothing,
    and a released lock leaves no lock file."""
    from lfd.jobcontrol import OutputBusy, output_lock

    cell = tmp_path / "study" / "method=lr,seed=0"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from lfd.jobcontrol import output_lock\n"
            f"with output_lock({str(cell)!r}, 'test'):\n print('held', flush=True); sys.stdin.read()",
        ],
        cwd=REPO,
        env=_env(),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        before = sorted(tmp_path.rglob("*"))
        with pytest.raises(OutputBusy, match=f"{cell}.* pid {holder.pid} "):
            with output_lock(cell, "second"):
                pytest.fail("a second holder got the lock")
        assert sorted(tmp_path.rglob("*")) == before
    finally:
        holder.communicate("")
    assert not list(tmp_path.rglob("*.lock"))
    with output_lock(cell, "after release") as lock:
        assert lock.exists()
    assert not lock.exists()


# ------------------------------------------------- two processes on one cell; rerun artifacts
def _stage(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "lfd", *args], cwd=REPO, env=_env(), capture_output=True, text=True, timeout=600, **kw
    )


def _files(root: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def test_two_processes_on_one_cell_and_a_rerun_leave_one_run_and_one_artifact_folder(tmp_path):
    from lfd import tracking

    res = tmp_path / "res"
    common = [f"results_dir={res}", "budget=ci"]
    info = tracking.init_store(
        f"sqlite:///{res}/mlflow.db", str(res / "mlartifacts"), {"sculpt_table1": "sculpt_table1"}
    )
    (res / "mlflow").mkdir()
    (res / "mlflow/init.json").write_text(json.dumps(info))
    for stage in ("synth", "align"):
        r = _stage(stage, *common)
        assert r.returncode == 0, r.stderr[-3000:]
    cell = res / "sculpt_table1/method=lr,seed=0"
    lock = cell.parent / f".{cell.name}.lock"
    first = subprocess.Popen(
        [sys.executable, "-m", "lfd", "table1", *common],
        cwd=REPO,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.time() + 300
        while not (lock.exists() and lock.read_text()):  # the first process holds the cell's lock: pause it there
            assert first.poll() is None and time.time() < deadline, first.stdout.read()[-3000:]
            time.sleep(0.01)
        os.kill(first.pid, signal.SIGSTOP)
        before = _files(res)
        second = _stage("table1", *common)
        assert second.returncode != 0
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and f"pid {first.pid} " in lines[0] and str(cell) in lines[0], second.stderr
        assert _files(res) == before  # the second process wrote nothing
    finally:
        os.kill(first.pid, signal.SIGCONT)
    out = first.communicate(timeout=600)[0]
    assert first.returncode == 0, out[-3000:]
    db = res / "mlflow.db"

    def cell_runs_and_folders():
        runs = mlflow_runs(db, "sculpt_table1", "tags.`lfd.role` = 'cell'", deleted=True)
        return runs, sorted(p.name for p in (res / "mlartifacts/sculpt_table1").iterdir())

    runs, folders = cell_runs_and_folders()
    assert [r.info.status for r in runs] == ["FINISHED"] and folders == [runs[0].info.run_id]
    r = _stage("table1", *common)  # a rerun replaces the run and its artifacts
    assert r.returncode == 0, r.stderr[-3000:]
    runs2, folders2 = cell_runs_and_folders()
    assert [x.info.status for x in runs2] == ["FINISHED"] and folders2 == [runs2[0].info.run_id] != folders
    assert not list(res.rglob("*.lock"))


# ------------------------------------------------------ a failed batch keeps its finished cells
def _file_ids(root: Path) -> dict:
    """(inode, mtime) of each file of the cells under ``root``: a file written anew changes it."""
    return {p.relative_to(root): (p.stat().st_ino, p.stat().st_mtime_ns) for p in root.glob("[!.]*/*") if p.is_file()}


def test_a_failed_batch_keeps_its_finished_cells_and_a_rerun_computes_only_the_rest(tmp_path):
    """Snakemake deletes every output of a failed job. The cells the batch finished come back on
    its rerun as the same files (same inode and mtime: not computed again), the failed cell is computed;
    once an input has changed, the kept cells are computed again; a batch that succeeded leaves
    no keep behind."""
    from lfd.jobcontrol import output_lock

    res = tmp_path / "res"
    common = [f"results_dir={res}", "budget=ci", "tracking=off", "task=sculpt", "seed=0"]
    for stage in ("synth", "align"):
        r = _stage(stage, *common)
        assert r.returncode == 0, r.stderr[-3000:]
    batch = ["batch", "fit-policy", *common, "--cell", "method=lr", "--cell", "method=lwr", "--cell", "method=gwdl"]
    pol = res / "policies/sculpt"
    lr, lwr, gwdl = "method=lr,seed=0", "method=lwr,seed=0", "method=gwdl,order=3,seed=0"  # their directories

    def run_batch(busy: str):
        with output_lock(pol / busy, "test"):  # that cell fails: another process writes it
            r = _stage(*batch)
        assert r.returncode == 1 and "1 of 3 cells failed" in r.stderr, r.stdout[-3000:] + r.stderr[-3000:]
        made = _file_ids(pol)
        for f in made:  # what Snakemake does with the outputs of a failed job
            (pol / f).unlink()
        return r, made

    _, first = run_batch(lwr)
    assert {f.parts[0] for f in first} == {lr, gwdl}
    r, second = run_batch(gwdl)
    assert r.stdout.count("restored as the batch that finished it left it") == 1
    lr_files = {f: ino for f, ino in first.items() if f.parts[0] == lr}
    assert {f: second[f] for f in lr_files} == lr_files  # lr restored, lwr computed
    assert {f.parts[0] for f in second} == {lr, lwr}

    aligned = res / "aligned/sculpt/seed=0/aligned.npz"
    os.utime(aligned, ns=(aligned.stat().st_atime_ns, aligned.stat().st_mtime_ns + 10**9))  # an input changed
    r = _stage(*batch)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "restored" not in r.stdout
    third = _file_ids(pol)
    assert {f.parts[0] for f in third} == {lr, lwr, gwdl}
    assert not set(third.values()) & (set(first.values()) | set(second.values()))  # every cell computed anew
    assert sorted(p.name for p in pol.iterdir()) == sorted([lr, lwr, gwdl])  # no keep left


# ------------------------------------------------------------------ Snakemake and its jobs
def _stage_processes(wd: Path) -> list[int]:
    """pids of the ``python -m lfd`` processes working in ``wd``."""
    import psutil

    out = []
    for p in psutil.process_iter(["cmdline", "cwd"]):
        try:
            cl = p.info["cmdline"] or []
            if p.info["cwd"] == str(wd) and "-m" in cl and "lfd" in cl:
                out.append(p.pid)
        except psutil.Error:
            pass
    return out


def _running_runs(db: Path) -> list:
    import sqlite3

    if not db.exists():
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute("select run_uuid, name from runs where status = 'RUNNING'").fetchall()
    except sqlite3.OperationalError:  # no tables yet
        return []
    finally:
        con.close()


@pytest.mark.workflow
@pytest.mark.slow  # Snakemake reads the workflow first (tens of seconds)
def test_sigint_to_snakemake_stops_its_running_stage(tmp_path):
    wd = copy_repo(tmp_path)
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "--workflow-profile",
        "workflow/profiles/ci",
        "results/ci/mlflow/init.json",
    ]
    sm = subprocess.Popen(cmd, cwd=wd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 1800  # Snakemake builds its DAG first: minutes on a loaded machine
        while not _stage_processes(wd):
            assert sm.poll() is None and time.time() < deadline, sm.stdout.read()[-3000:]
            time.sleep(0.1)
        time.sleep(2.0)  # the stage is at work (MLflow store, experiments, study runs)
        sm.send_signal(signal.SIGINT)
        t0 = time.time()
        while _stage_processes(wd) and time.time() - t0 < 15:
            time.sleep(0.1)
        stopped_after = time.time() - t0
        out = sm.communicate(timeout=120)[0]
    finally:
        sm.kill()
    assert not _stage_processes(wd), out[-3000:]
    assert stopped_after < 12, f"the stage ran on for {stopped_after:.1f} s after the SIGINT"  # lfd_stop.GRACE_S + 2
    assert _running_runs(wd / "results/ci/mlflow.db") == []
    assert sm.returncode != 0 and "lfd: SIGINT: stopping" in out and "Traceback" not in out, out[-3000:]
    assert not (wd / "results/ci/mlflow/init.json").exists()


@pytest.mark.workflow
@pytest.mark.slow  # Snakemake reads the workflow first (tens of seconds)
def test_sigint_while_snakemake_builds_its_dag_prints_one_line(tmp_path):
    wd = copy_repo(tmp_path)
    cmd = [sys.executable, "-m", "snakemake", "--workflow-profile", "workflow/profiles/ci", "-n"]
    sm = subprocess.Popen(cmd, cwd=wd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for line in sm.stdout:
            lines.append(line)
            if line.startswith("Building DAG of jobs"):
                sm.send_signal(signal.SIGINT)
                break
        lines += sm.stdout.readlines()
        sm.wait(timeout=120)
    finally:
        sm.kill()
    after = "".join(lines[lines.index(next(ln for ln in lines if ln.startswith("Building DAG"))) + 1 :])
    assert sm.returncode == 128 + signal.SIGINT, "".join(lines)[-3000:]
    assert after.strip().splitlines() == [
        "lfd: SIGINT while Snakemake read the workflow and built its DAG: stopped, no job had started"
    ], after


@pytest.mark.workflow
@pytest.mark.slow
def test_a_failed_batch_job_keeps_its_finished_cells_under_snakemake(tmp_path):
    """The real thing: Snakemake fails the fit_policy job (one cell's output is locked by another
    process) and removes its outputs; the rerun restores the finished cells (same inodes) and
    computes the failed one."""
    from lfd.jobcontrol import output_lock

    wd = copy_repo(tmp_path)
    pol = wd / "results/ci/policies/sculpt"
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "--workflow-profile",
        "workflow/profiles/ci",
        "--cores",
        "1",
        "results/ci/policies/sculpt/method=lr,seed=0/policy.pkl",
    ]
    with output_lock(pol / "method=lwr,seed=0", "test"):  # GEN_VARIANTS has lr, lwr and more
        r = subprocess.run(cmd, cwd=wd, env=_env(), capture_output=True, text=True, timeout=1800)
        kept = {p.parent.parent.name: p.stat().st_ino for p in pol.glob(".*.done/files/policy.pkl")}
    out = r.stdout + r.stderr
    assert r.returncode != 0 and "1 of" in out and "cells failed" in out, out[-3000:]
    assert not list(pol.glob("*/policy.pkl"))  # Snakemake removed the outputs of the failed job
    assert len(kept) >= 2 and ".method=lwr,seed=0.done" not in kept, kept
    r = subprocess.run(cmd, cwd=wd, env=_env(), capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    log = (wd / "results/ci/logs/fit_policy/seed=0.log").read_text()
    assert log.count("restored as the batch that finished it left it") == len(kept), log[-3000:]
    # the same inodes, which the keeps held on to (Snakemake touches its outputs: their mtime is new)
    assert {
        f".{p.parent.name}.done": p.stat().st_ino for p in pol.glob("*/policy.pkl") if f".{p.parent.name}.done" in kept
    } == kept
    assert (pol / "method=lwr,seed=0/policy.pkl").is_file() and not list(pol.glob(".*"))
