"""Every world, every method: one cell at the ci budget ends in a physical outcome, never a divergence.

A cell is the whole pipeline of a study (synthesise demos, warp them into a held-out test scene,
fit, execute): the run must finish (a diverged simulation raises and fails the test), with finite
task metrics and the robot outcomes (slips, stalls) recorded.
"""

from __future__ import annotations

import math

import pytest

from lfd.data import load_demo
from lfd.experiments.deformable import METHODS, controller_plan, warp_to_scene
from lfd.settings import LearnerSettings
from lfd.sim.deformable import run_episode, scene_cloud, synthesize
from lfd.tasks import scene_seed

CASES = [
    ("whiteboard", {}, None, "erased_fraction"),
    ("rope", {"length_m": 1.6}, None, "loop_diameter_m"),
    pytest.param("pipe", {}, None, "slack_m", marks=pytest.mark.slow),
    pytest.param("towel", {}, "straighten", "coverage", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("task,scene,stage,metric", CASES)
def test_each_method_ends_in_a_physical_outcome(tmp_path, task, scene, stage, metric):
    paths = synthesize(task, {}, 0, 2, tmp_path, stage=stage)
    demos = [load_demo(p) for p in paths]
    ss = scene_seed(0)
    voxel = 0.02 if task == "towel" else None
    w = warp_to_scene(demos, scene_cloud(task, scene, ss, stage=stage), voxel_m=voxel)
    st = LearnerSettings()
    for method in METHODS:
        plan, _ = controller_plan(w, method, st)
        res = run_episode(task, scene, ss, plan, stage=stage)
        assert not math.isnan(res[metric]), (method, res)
        for k in ("slipped", "slip_force_N", "stall_fraction"):
            assert k in res and math.isfinite(res[k]), (method, k, res)
        assert 0.0 <= res["stall_fraction"] <= 1.0
