"""workflow/scripts/compare_runs.py on synthetic study tables of known differences."""

import importlib.util
import sys
from pathlib import Path

import pandas as pd

SCRIPT = Path(__file__).resolve().parents[1] / "workflow" / "scripts" / "compare_runs.py"
spec = importlib.util.spec_from_file_location("compare_runs", SCRIPT)
cmp = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = cmp
spec.loader.exec_module(cmp)


def _write(root: Path, shift_sd: float = 0.0, drop_row: bool = False):
    d = pd.DataFrame(
        {
            "scene": ["length_m=1.3", "length_m=1.6"],
            "variant": ["method=ours", "method=ours"],
            "n_seeds": [5, 5],
            "tighten.loop_diameter_m.mean": [0.05, 0.08],
            "tighten.loop_diameter_m.sd": [0.02, 0.04],
            "tighten.n_ok": [5, 5],
        }
    )
    d.loc[1, "tighten.loop_diameter_m.mean"] += shift_sd * 0.04
    if drop_row:
        d = d.iloc[:1]
    (root / "rope_tighten").mkdir(parents=True)
    d.to_csv(root / "rope_tighten" / "summary.csv", index=False)
    s = pd.DataFrame(
        {
            "medium": ["clay"],
            "variant": ["method=lr"],
            "scale_n": [0.8],
            "scale_p": [1.0],
            "E_n_mean": [0.14],
            "E_n_sd": [0.05],
            "dev_n_median": [0.35],
            "label": ["LR"],
        }
    )
    (root / "sculpt_interp").mkdir(parents=True)
    s.to_csv(root / "sculpt_interp" / "summary.csv", index=False)


def test_identical_runs_agree(tmp_path, capsys):
    _write(tmp_path / "a")
    _write(tmp_path / "b")
    assert cmp.main(["--reference", str(tmp_path / "a"), "--results", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "| rope_tighten | 2 | 2 |" in out and "every study agrees" in out


def test_a_mean_two_sd_away_differs_and_is_the_worst_cell(tmp_path, capsys):
    _write(tmp_path / "a")
    _write(tmp_path / "b", shift_sd=2.0)
    assert cmp.main(["--reference", str(tmp_path / "a"), "--results", str(tmp_path / "b")]) == 1
    out = capsys.readouterr().out
    assert (
        "worst cell: rope_tighten / length_m=1.6, method=ours / tighten.loop_diameter_m: 0.08 -> 0.16 (2.00 seed sd)"
        in out
    )
    # half a seed sd is within the spread
    _write(tmp_path / "c", shift_sd=0.5)
    assert cmp.main(["--reference", str(tmp_path / "a"), "--results", str(tmp_path / "c")]) == 0


def test_a_missing_row_or_study_fails(tmp_path, capsys):
    _write(tmp_path / "a")
    _write(tmp_path / "b", drop_row=True)
    assert cmp.main(["--reference", str(tmp_path / "a"), "--results", str(tmp_path / "b")]) == 1
    assert "missing row" in capsys.readouterr().out
    (tmp_path / "e").mkdir()
    assert cmp.main(["--reference", str(tmp_path / "a"), "--results", str(tmp_path / "e")]) == 1


def _cell(root: Path, study: str, cell: str, metrics: dict):
    import json

    d = root / study / cell
    d.mkdir(parents=True)
    (d / "metrics.json").write_text(json.dumps({"cell_identity": "x", "metrics": metrics}))


def test_cells_mode_needs_every_shared_cell_to_report_the_same_metrics(tmp_path, capsys):
    ref, new = tmp_path / "ref", tmp_path / "new"
    m = {"tighten.loop_diameter_m": 0.0412, "tighten.slip_time_s": -1.0, "tighten.wall_s": 30.0}
    for root in (ref, new):
        _cell(root, "rope_tighten", "length_m=1.6,method=ours,seed=0", m)
    _cell(ref, "rope_tighten", "length_m=1.6,method=ours,seed=1", m)  # a cell only the reference holds
    # timings may differ; a physical time (slip_time_s) may not
    _cell(new, "whiteboard_erase", "default,method=ours,seed=0", {**m, "tighten.wall_s": 31.5})
    _cell(ref, "whiteboard_erase", "default,method=ours,seed=0", m)
    assert cmp.main(["--cells", "--reference", str(ref), "--results", str(new)]) == 0
    assert "2 cells compared, 2 identical; 1 cells in only one" in capsys.readouterr().out

    _cell(new, "rope_tighten", "length_m=1.6,method=ours,seed=1", {**m, "tighten.slip_time_s": 2.5})
    assert cmp.main(["--cells", "--reference", str(ref), "--results", str(new)]) == 1
    out = capsys.readouterr().out
    assert "seed=1: tighten.slip_time_s -1.0 -> 2.5" in out and "3 cells compared, 2 identical" in out


def test_cells_mode_with_no_common_cell_fails(tmp_path):
    _cell(tmp_path / "ref", "rope_tighten", "a", {"x": 1.0})
    _cell(tmp_path / "new", "rope_tighten", "b", {"x": 1.0})
    assert cmp.main(["--cells", "--reference", str(tmp_path / "ref"), "--results", str(tmp_path / "new")]) == 1
