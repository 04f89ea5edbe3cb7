"""The parked Pandas reach what the rope task needs: the rope ends, and a tight knot's span along the tails.

A tight overhand knot takes up 0.134-0.174 m of the 1 cm capsule rope (measured by pulling both ends
of the seeded scenes apart until the tension reached 5 N, ``benchmarks/rope_reach.py``); the tails
then run straight, so on the 2.0 m rope the hands end 1.847-1.864 m apart at 5 N (seeds 0-4) and
at most 1.870 m at 10 N: the span the arms must reach, whatever the placement rule assumed.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from lfd.sim.joint_execution import joint_trajectory
from lfd.sim.rope import RopeWorld

#: End-to-end distance (m) of a tight knot on the 2.0 m rope (see the module docstring).
TIGHT_SPAN_2M_M = 1.87

DOWN = np.asarray(p.getQuaternionFromEuler([math.pi, 0.0, 0.0]))  # fingers pointing down


def _tails(world: RopeWorld) -> tuple[np.ndarray, np.ndarray]:
    """The rope's true ends (2, 3) m and outward tail directions (2, 3) in the table plane."""
    nd = world.nodes()
    ends = nd[[0, -1]]
    o = ends - nd[[3, -4]]
    o[:, 2] = 0.0
    return ends, o / np.linalg.norm(o, axis=1, keepdims=True)


def _ik_errors(world: RopeWorld, path: np.ndarray) -> np.ndarray:
    """Per-step IK (fingers down) of the parked arms along ``path`` (T, 2, 3) m: FK errors (T, 2) m."""
    arms = world.robot.arms
    q0, _ = arms.joint_state()
    _, info = joint_trajectory(
        arms,
        path,
        np.broadcast_to(DOWN, path.shape[:2] + (4,)),
        np.arange(path.shape[0], dtype=float),
        q0,
        tol_m=10.0,
        smooth_s=0.0,
        return_info=True,
    )
    return info["fk_error_m"]


def _reach_then_pull(start, ends, o, travel_m, lift_m=0.03, n_reach=30, step_m=0.01):
    """Hand path: start -> rope ends, then ``travel_m`` outward along the tails (lifting ``lift_m``)."""
    a = np.linspace(0.0, 1.0, n_reach)[:, None, None]
    u = np.linspace(0.0, travel_m, int(math.ceil(travel_m / step_m)) + 1)
    lift = np.array([0.0, 0.0, lift_m]) * np.clip(u / 0.1, 0.0, 1.0)[:, None, None]
    return np.concatenate([start[None] + a * (ends - start)[None], ends[None] + u[:, None, None] * o[None] + lift])


@pytest.mark.parametrize("seed", [0, 3])
def test_parked_arms_reach_a_tight_2m_knot_span(seed):
    with RopeWorld({"length_m": 2.0, "mode": "panda"}, seed=seed) as w:
        ends, o = _tails(w)
        start, _ = w.robot.ee_pose()

        def spacing(s):
            return float(np.linalg.norm((ends[1] + s * o[1] - ends[0] - s * o[0])[:2]))

        lo, hi = 0.0, 2.0  # travel per hand at which the hands are the tight span apart (bisection)
        for _ in range(40):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if spacing(mid) < TIGHT_SPAN_2M_M else (lo, mid)
        travel = hi
        assert travel > 0.6  # the tight knot needs more than 0.6 m of travel per hand on this rope
        path = _reach_then_pull(start, ends, o, travel)
        err = _ik_errors(w, path)
        assert spacing(travel) == pytest.approx(TIGHT_SPAN_2M_M, abs=1e-3)
        assert err.max() <= 0.01, f"IK misses the tight-knot path by {100 * err.max():.1f} cm"


@pytest.mark.parametrize("seed", [0, 4])
def test_parked_arms_reach_the_ends_of_a_1_3m_rope(seed):
    with RopeWorld({"length_m": 1.3, "mode": "panda"}, seed=seed) as w:
        ends, _ = _tails(w)
        start, _ = w.robot.ee_pose()
        # the hands hold their start pose, 8 cm above the rope ends as the scene was built (the rope then
        # settles onto the table by about 1 cm)
        assert np.abs(start[:, :2] - ends[:, :2]).max() < 0.01
        assert np.all(np.abs(start[:, 2] - ends[:, 2] - 0.08) < 0.02)
        a = np.linspace(0.0, 1.0, 30)[:, None, None]
        err = _ik_errors(w, start[None] + a * (ends - start)[None])
        assert err.max() <= 0.01, f"IK misses the rope ends by {100 * err.max():.1f} cm"


@pytest.mark.parametrize("length_m", [1.3, 2.0])
def test_rope_length_seen_in_the_cloud(length_m):
    # the silhouette's area over the rope's diameter: the placement's only knowledge of the length
    with RopeWorld({"length_m": length_m, "mode": "panda", "settle_s": 0.0}, seed=1) as w:
        assert w.panda_placement["rope_length_est_m"] == pytest.approx(length_m, rel=0.15)
