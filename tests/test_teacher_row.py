"""The ceiling row of the deformable studies: the scripted teacher's own plan on a test scene."""

from __future__ import annotations

import numpy as np

from lfd.experiments.deformable import METHOD_LABELS, teacher_test_plan
from lfd.paths import method_names, parse_variant
from lfd.sim.deformable import make_world, teacher_plan
from lfd.tasks import scene_seed

PARAMS = {"mode": "floating"}


def test_teacher_row_is_the_teacher_on_the_test_scene():
    ss = scene_seed(0)
    plan = teacher_test_plan("whiteboard", PARAMS, ss)
    with make_world("whiteboard", PARAMS, ss) as w:
        ref = teacher_plan("whiteboard", w, ss, PARAMS)
        lo, hi = w.ink_bbox()
    np.testing.assert_allclose(plan.pos_m, ref.pos_m)
    np.testing.assert_allclose(plan.force_N, ref.force_N)
    # it wipes this scene's ink (the privileged state), not a demo scene's
    xy = plan.pos_m[plan.stage == 1, 0, :2]
    centre = xy.mean(axis=0)
    assert np.all(np.abs(centre - (lo + hi) / 2) < 0.03), (centre, (lo + hi) / 2)


def test_teacher_is_a_known_method_with_a_label():
    assert "teacher" in method_names()
    assert parse_variant("method=teacher") == ["method=teacher"]
    assert "ceiling" in METHOD_LABELS["teacher"]
