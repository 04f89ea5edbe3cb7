"""A file made under another budget or config is never taken as up to date.

Two guards: each budget writes under its own results root (conf/budget/*.yaml), and each
stage compares what made its input (recorded in the file) with its own config
(lfd.provenance), refusing with one line that says what differs and how to remake it.
"""

from __future__ import annotations

import pytest

from lfd import cli
from lfd.cli_errors import compose_config
from lfd.config import config_hash
from lfd.data import load_arrays
from lfd.provenance import StaleInputError, check_made_by, differences


# ---------------------------------------------------------------------------- plain checks
def test_differences_lists_nested_keys_and_treats_a_tuple_as_its_list():
    rec = {"task": "rope", "params": {"length_m": 1.3, "pull": (0.1, 0.2), "dt_s": 0.001}}
    exp = {"task": "rope", "params": {"length_m": 1.6, "pull": [0.1, 0.2], "extra": 1}}
    assert differences(rec, exp) == [
        ("params.dt_s", 0.001, None),
        ("params.extra", None, 1),
        ("params.length_m", 1.3, 1.6),
    ]
    assert differences(rec, rec) == []
    assert differences({"x": float("nan")}, {"x": float("nan")}) == []


def test_check_made_by_says_what_differs_and_how_to_remake():
    check_made_by("f.npz", {"a": 1}, {"a": 1}, "remake it")  # agrees: silent
    with pytest.raises(StaleInputError) as e:
        check_made_by("results/demos/x.npz", {"a": 1, "b": [1, 2]}, {"a": 2, "b": [1, 2]}, "python -m lfd synth")
    msg = str(e.value)
    assert "results/demos/x.npz" in msg and "a is 1 in the file, 2 in this run" in msg
    assert "`python -m lfd synth`" in msg and "b is" not in msg
    assert isinstance(e.value, ValueError)  # the CLI prints it as one line


# ----------------------------------------------------------------------- budget roots
@pytest.mark.parametrize("key", ["demos_dir", "aligned", "cell_dir", "warped_dir", "scene_cell_dir", "tracking_init"])
def test_each_budget_has_its_own_results_root(key):
    full = compose_config(["task=rope", "study=rope_tighten"])
    ci = compose_config(["task=rope", "study=rope_tighten", "budget=ci"])
    assert full.paths[key].startswith("results/") and not full.paths[key].startswith("results/ci/")
    assert ci.paths[key].startswith("results/ci/")
    assert ci.tracking.tracking_uri == "sqlite:///results/ci/mlflow.db"
    # an explicit results_dir still wins, and where results land is not part of a cell's identity
    moved = compose_config(["task=rope", "study=rope_tighten", "budget=ci", "results_dir=/tmp/elsewhere"])
    assert moved.paths[key].startswith("/tmp/elsewhere/")
    assert config_hash(moved) == config_hash(ci)


# --------------------------------------------------------------------- consumer checks
def _lfd(*args) -> int:
    """``python -m lfd`` in this process: its exit status (a failing stage exits 1)."""
    try:
        return cli.main(list(args))
    except SystemExit as e:
        return e.code


def test_full_budget_demos_made_first_are_not_used_by_a_ci_align(tmp_path, capsys):
    # By hand: full-budget sculpting demos where a ci run (same results_dir,
    # overridden) looks for its own. The ci align refuses them and says how to remake.
    res = f"results_dir={tmp_path}"
    assert _lfd("synth", "task=sculpt", "seed=0", res, "tracking=off") == 0
    assert _lfd("align", "task=sculpt", "seed=0", res, "tracking=off", "budget=ci") == 1
    err = capsys.readouterr().err
    assert "demo_1.npz was made by another configuration than this run's: config_hash is" in err
    assert "python -m lfd synth task=sculpt seed=0 budget=ci" in err
    assert not list(tmp_path.glob("aligned/**/*.npz"))


def test_aligned_demos_of_another_dtw_config_are_refused(tmp_path, capsys):
    res = f"results_dir={tmp_path}"
    for stage in ("synth", "align"):
        assert _lfd(stage, "task=sculpt", "seed=0", res, "tracking=off", "budget=ci") == 0
    cfg = compose_config(["task=sculpt", "seed=0", res, "budget=ci"])
    arrays, meta = load_arrays(cfg.paths.aligned)
    assert meta["config_hash"] == config_hash(cfg, ("task", "sim", "seed", "align"))
    # the same file, read by a run that aligns on other features
    assert _lfd("table1", "task=sculpt", "seed=0", res, "tracking=off", "budget=ci", "align.features=[x_m]") == 1
    assert "aligned.npz was made by another configuration" in capsys.readouterr().err


def test_deformable_demos_of_other_task_parameters_are_refused(tmp_path, capsys):
    # one whiteboard demo made with the board's friction 0.4, warped by a run that says 0.6
    res = f"results_dir={tmp_path}"
    common = ["task=whiteboard", "seed=0", res, "tracking=off", "budget=ci", "task.n_demos=1"]
    assert _lfd("synth", *common) == 0
    assert _lfd("warp", *common, "task.params.friction=0.6") == 1
    err = capsys.readouterr().err
    assert (
        "demo_0.npz was made by another configuration than this run's: params.friction is 0.4 in the file, "
        "0.6 in this run" in err
    )
    assert "python -m lfd synth task=whiteboard task.stage=erase seed=0 budget=ci" in err
