"""workflow/scripts/study_wall_times.py: per-study wall time from Snakemake's own logs."""

from __future__ import annotations

import importlib.util
from datetime import timedelta
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "study_wall_times", Path(__file__).resolve().parents[1] / "workflow" / "scripts" / "study_wall_times.py"
)
swt = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(swt)

LOG = """Assuming unrestricted shared filesystem usage.
localrule execute_cell:
    input: results/warped/rope/length_m=1.6,seed=0/tighten.npz
    output: results/rope_tighten/length_m=1.6,method=ours,seed=0/results.csv, results/rope_tighten/x/plan.npz
rule synth:
    output: results/demos/rope/seed=0/tighten/demo_0.npz
2 of 3 steps (67%) done
Elapsed time: 0:45:07.875991
"""


def test_one_log_is_attributed_to_its_study(tmp_path):
    info = swt.parse_log(LOG)
    assert info["elapsed"] == timedelta(minutes=45, seconds=7.875991)
    assert set(info["studies"]) == {"rope_tighten"} and (info["done"], info["total"]) == (2, 3)


def test_a_failed_run_and_its_completion_are_summed(tmp_path):
    full = LOG.replace("2 of 3", "3 of 3")
    (tmp_path / "a.snakemake.log").write_text(full.replace("0:45:07.875991", "0:10:00"))  # older, complete
    (tmp_path / "b.snakemake.log").write_text(LOG)  # 2 of 3 steps: a cell failed
    (tmp_path / "c.snakemake.log").write_text(full.replace("0:45:07.875991", "0:00:40"))  # reruns it
    (tmp_path / "d.snakemake.log").write_text("no elapsed line: a killed run\n")
    text = swt.table(sorted(tmp_path.glob("*.log")))
    assert "| `rope_tighten` | 2 | 5 | 0:45:48 |" in text


def test_an_incomplete_study_says_so(tmp_path):
    (tmp_path / "a.snakemake.log").write_text(LOG)
    assert "| `rope_tighten` | 1 | 2 (incomplete) | 0:45:08 |" in swt.table([tmp_path / "a.snakemake.log"])
