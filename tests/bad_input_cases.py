"""Wrong inputs a user can make, and the message each gives.

One list, used twice: ``tests/test_bad_input.py`` asserts every message, and
``workflow/scripts/bad_input_table.py`` renders the table of docs/bad_input.md from the
same cases (the messages are never typed into the docs by hand).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np


@dataclass
class Case:
    what: str  # what the user did, as they would type or do it
    run: Callable[[Path], None]  # must raise
    expect: str  # substring of the message
    exc: type = Exception


def _compose_validate(*overrides):
    """Compose as ``python -m lfd <stage> <overrides>`` does (lfd's messages for config mistakes), then validate."""
    from lfd.cli_errors import compose_config
    from lfd.config import validate

    validate(compose_config(overrides))


def _warp_without_demos(tmp: Path):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from lfd.config import CONF_DIR, register_configs, validate
    from lfd.stages.deformable import warp_stage

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["task=rope", f"results_dir={tmp}", "tracking=off"])
    warp_stage(cfg, validate(cfg))


def _demo(tmp: Path, n=50):
    from lfd.data import Demo

    t = np.arange(n) * 1e-3
    z = np.zeros((n, 2))
    return Demo("sculpt", {"t_s": t, "x_m": z, "xd_m_s": z, "xdd_m_s2": z, "f_N": z.copy()})


def _nan_force(tmp: Path):
    from lfd.data import load_demo

    d = _demo(tmp)
    d.channels["f_N"][10, 0] = np.nan
    p = tmp / "demo_1.npz"
    np.savez(p, __kind__="sculpt", __meta__="{}", **d.channels)
    load_demo(p)


def _truncated(tmp: Path):
    from lfd.data import load_demo, save_demo

    p = save_demo(tmp / "demo_2.npz", _demo(tmp))
    p.write_bytes(p.read_bytes()[:300])
    load_demo(p)


def _missing_demo(tmp: Path):
    from lfd.data import load_demo

    load_demo(tmp / "results/demos/sculpt/seed=0/demo_1.npz")


def _missing_channel(tmp: Path):
    d = _demo(tmp)
    del d.channels["xdd_m_s2"]
    d.validate()


def _gwdl_unequal(tmp: Path):
    from lfd.policies import GWDL

    rng = np.random.default_rng(0)
    GWDL(order=2).fit(rng.random((7, 3)), rng.random(7), groups=np.array([0, 0, 0, 0, 1, 1, 1]))


def _gwdl_single(tmp: Path):
    from lfd.policies import GWDL

    GWDL(order=1).fit(np.random.default_rng(0).random((5, 3)), np.ones(5), groups=np.zeros(5, int))


def _empty_cloud(tmp: Path):
    from lfd.registration.pointcloud import validate_cloud

    validate_cloud(np.zeros((0, 3)))


def _dtw_empty(tmp: Path):
    from lfd.align import dtw_path

    dtw_path(np.zeros((0, 2)), np.zeros((3, 2)))


def _wrong_features(tmp: Path):
    from lfd.policies import LR

    LR().fit(np.random.default_rng(0).random((10, 3)), np.ones(10)).predict(np.ones((2, 5)))


def _diverging(tmp: Path):
    from lfd.sim.sculpt.device import SculptWorld

    SculptWorld().execute(np.array([0.0, 1.0]), np.array([[0.0, 5e4], [0.0, 5e4]]))


def _lwpr_bad(tmp: Path):
    from lfd.policies import LWPR

    LWPR(w_gen=1.5).fit(np.random.default_rng(0).random((5, 2)), np.ones(5))


CASES = [
    Case(
        "unknown method: `python -m lfd table1 method=foo`",
        lambda t: _compose_validate("method=foo"),
        "unknown method 'foo': choose one of force_default_gains, gmr, gwdl, kinematic, lr, lwpr, lwr, ours",
    ),
    Case("a misspelt method: `method=gwld`", lambda t: _compose_validate("method=gwld"), "did you mean gwdl?"),
    Case(
        "unknown task: `python -m lfd synth task=knitting`",
        lambda t: _compose_validate("task=knitting"),
        "unknown task 'knitting': choose one of pipe, rope, sculpt, towel, whiteboard",
    ),
    Case(
        "unknown medium: `sim/medium=wax`",
        lambda t: _compose_validate("sim/medium=wax"),
        "unknown sim/medium 'wax': choose one of clay, coupled_clay, viscoelastic",
    ),
    Case(
        "a nested group without its parent: `medium=clay`",
        lambda t: _compose_validate("medium=clay"),
        "'medium' is the config group sim/medium: write sim/medium=clay",
    ),
    Case(
        "an existing key added with +: `+seed=3`",
        lambda t: _compose_validate("+seed=3"),
        "'+seed=3' adds a key that already exists: write seed=3",
    ),
    Case(
        "a list of values without -m: `method=lr,lwr`",
        lambda t: _compose_validate("method=lr,lwr"),
        "to sweep over them add -m",
    ),
    Case(
        "a scene with an unquoted '=': `scene=length_m=1.3`",
        lambda t: _compose_validate("task=rope", "scene=length_m=1.3"),
        "quote it for Hydra, and the whole for the shell: \"scene='length_m=1.3'\"",
    ),
    Case(
        "a missing '=': `python -m lfd synth seed 1`",
        lambda t: _compose_validate("seed", "1"),
        "'seed' is not an override (no '='): write seed=1",
    ),
    Case(
        "an unclosed list: `task.depths_m=[0.008,0.012`",
        lambda t: _compose_validate("task.depths_m=[0.008,0.012"),
        "cannot read the override 'task.depths_m=[0.008,0.012': write key=value",
    ),
    Case(
        "a seed that is not a number: `seed=abc`",
        lambda t: _compose_validate("seed=abc"),
        "'seed=abc': Value 'abc' of type 'str' could not be converted to Integer",
    ),
    Case(
        "a typo in a top-level key: `sedd=1`",
        lambda t: _compose_validate("sedd=1"),
        "unknown key 'sedd': the top level has",
    ),
    Case(
        "negative scale factor: `study.scales_n=[-0.8]`",
        lambda t: _compose_validate("study=sculpt_interp", "study.scales_n=[-0.8]"),
        "config key study.scales_n[0] must be a finite number > 0, got -0.8",
    ),
    Case(
        "zero depth: `task.depths_m=[0.008,0,0.016]`",
        lambda t: _compose_validate("task.depths_m=[0.008,0,0.016]"),
        "config key task.depths_m[1] must be a finite number > 0, got 0",
    ),
    Case(
        "zero speed: `task.insertion_speeds_m_s=[0.005,0.004,0]`",
        lambda t: _compose_validate("task.insertion_speeds_m_s=[0.005,0.004,0]"),
        "config key task.insertion_speeds_m_s[2] must be a finite number > 0",
    ),
    Case(
        "one speed per demo missing: `task.parallel_speeds_m_s=[0.01]`",
        lambda t: _compose_validate("task.parallel_speeds_m_s=[0.01]"),
        "give one value per demonstration",
    ),
    Case(
        "a length as a string: `task.parallel_length_m=long`",
        lambda t: _compose_validate("task.parallel_length_m=long"),
        "task.parallel_length_m",
    ),
    Case(
        "a typo in a key: `task.dept=0.01`",
        lambda t: _compose_validate("task.dept=0.01"),
        "unknown key 'task.dept': 'task' has demonstrator, depths_m, insertion_speeds_m_s, name, parallel_length_m, "
        "parallel_speeds_m_s, sensors; did you mean task.depths_m?",
    ),
    Case(
        "a typo in a task parameter: `task=rope task.params.lenght_m=1.6`",
        lambda t: _compose_validate("task=rope", "task.params.lenght_m=1.6"),
        "did you mean task.params.length_m?",
    ),
    Case(
        "negative device mass: `sim.device.mass_kg=-40`",
        lambda t: _compose_validate("sim.device.mass_kg=-40"),
        "config key sim.device.mass_kg must be a finite number > 0",
    ),
    Case(
        "negative DTW band: `align.window=-5`",
        lambda t: _compose_validate("align.window=-5"),
        "config key align.window must be >= 0",
    ),
    Case(
        "a malformed method variant in a study: `study.variants=[gwdl3]`",
        lambda t: _compose_validate("study=sculpt_interp", "study.variants=[gwdl3]"),
        "is not of the form 'method=<name>[,key=value...]'",
    ),
    Case("missing demo file (align before synth)", _missing_demo, "does not exist; run the `synth` stage first"),
    Case(
        "NaN force in a demonstration file",
        _nan_force,
        "channel 'f_N' contains 1 non-finite value(s) (NaN/inf), first at index (10, 0)",
    ),
    Case("truncated demonstration file", _truncated, "demo_2.npz is corrupted or truncated"),
    Case("demonstration without an acceleration channel", _missing_channel, "missing channel(s) ['xdd_m_s2']"),
    Case("GWDL on demos of different length", _gwdl_unequal, "GWDL needs time-aligned demos of equal length"),
    Case("GWDL on a single demo", _gwdl_single, "GWDL"),
    Case(
        "a query with the wrong number of features",
        _wrong_features,
        "X has 5 features, but LR is expecting 3 features as input",
    ),
    Case("LWPR with w_gen outside (0, 1)", _lwpr_bad, "w_gen"),
    Case("DTW on an empty sequence", _dtw_empty, "a is empty (0 samples)"),
    Case("an empty point cloud", _empty_cloud, "points is empty"),
    Case("a force profile that blows up the device", _diverging, "diverged at t ="),
    Case(
        "rope length 0: `task=rope task.params.length_m=0`",
        lambda t: _compose_validate("task=rope", "task.params.length_m=0"),
        "task.params.length_m",
    ),
    Case(
        "rope length typed in centimetres: `python -m lfd synth task=rope task.params.length_m=160`",
        lambda t: _compose_validate("task=rope", "task.params.length_m=160"),
        "task.params.length_m=160.0 is outside the range this world models, [1, 3] (160 looks like centimetres: use "
        "1.6 m)",
    ),
    Case(
        "an absurd rope length: `task=rope task.params.length_m=1e9`",
        lambda t: _compose_validate("task=rope", "task.params.length_m=1e9"),
        "task.params.length_m=1000000000.0 is outside the range this world models, [1, 3]",
    ),
    Case(
        "towel width typed in centimetres: `task=towel task.params.width_m=68`",
        lambda t: _compose_validate("task=towel", "task.params.width_m=68"),
        "(68 looks like centimetres: use 0.68 m)",
    ),
    Case(
        "board size typed in millimetres: `task=whiteboard task.params.board_size_m=[700,500]`",
        lambda t: _compose_validate("task=whiteboard", "task.params.board_size_m=[700,500]"),
        "task.params.board_size_m[0]=700.0 is outside the range this world models, [0.2, 2] (700 looks like "
        "millimetres: use 0.7 m)",
    ),
    Case(
        "an eraser pressed with 500 N: `task=whiteboard task.params.press_force_N=500`",
        lambda t: _compose_validate("task=whiteboard", "task.params.press_force_N=500"),
        "task.params.press_force_N=500.0 is outside the range this world models, [0, 40]",
    ),
    Case(
        "unknown execution of ours: `method=ours method.params.execution=magic`",
        lambda t: _compose_validate("task=rope", "method=ours", "method.params.execution=magic"),
        "execution must be 'learned' or 'pfactor'",
    ),
    Case(
        "towel size as a string: `task=towel task.params.width_m=wide`",
        lambda t: _compose_validate("task=towel", "task.params.width_m=wide"),
        "task.params.width_m",
    ),
    Case(
        "unknown method in a deformable study: `study=rope_tighten \"study.variants=['method=magic']\"`",
        lambda t: _compose_validate("study=rope_tighten", "study.variants=['method=magic']"),
        "unknown method 'magic'",
    ),
    Case(
        "a test scene size that is not a number: `scene='length_m=long'`",
        lambda t: _compose_validate("scene='length_m=long'"),
        "config key scene: value of 'length_m' must be a number",
    ),
    Case(
        "a negative test-scene size: `scene='length_m=-1.6'`",
        lambda t: _compose_validate("scene='length_m=-1.6'"),
        "config key scene: length_m must be a size > 0, got -1.6",
    ),
    Case(
        "a negative prior weight: `method=ours method.params.wp=-0.1`",
        lambda t: _compose_validate("method=ours", "method.params.wp=-0.1"),
        "method parameter wp must be >= 0",
    ),
    Case(
        "warping before the demos exist: `python -m lfd warp task=rope`",
        _warp_without_demos,
        "missing: run `python -m lfd synth task=rope task.stage=tighten seed=0` first",
    ),
]
