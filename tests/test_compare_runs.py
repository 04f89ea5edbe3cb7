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
