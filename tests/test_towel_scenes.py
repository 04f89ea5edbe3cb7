"""Towel scenes a person would straighten by their corners.

The crumpled towel (:mod:`lfd.sim.towel`: laid onto a few low seeded bumps, yaw within +-30 deg of
facing the robot) must show its four corners in the top-down cloud, be crumpled but not balled,
and the teacher must grasp the same two corners (those of the near long edge) in every demo.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from lfd.sim.towel import TowelWorld, near_edge_corners, towel_straighten_plan
from lfd.tasks import demo_seed

SIZES = {"68x42": (0.68, 0.42), "76x45": (0.76, 0.45), "90x42": (0.90, 0.42)}
#: A corner counts as seen if a cloud point lies within this distance of it horizontally ...
SEEN_XY_M = 0.02
#: ... and the cloud point nearest to it in xy is at its height (within this): nothing covers it.
ON_TOP_Z_M = 0.015


@functools.lru_cache(maxsize=None)
def _scene(size: str, seed: int) -> dict:
    W, H = SIZES[size]
    with TowelWorld({"width_m": W, "height_m": H}, seed=seed) as w:
        return {
            "nodes": w.nodes(),
            "cloud": w.cloud(),
            "coverage": w.metrics()["coverage"],
            "corners": w.corner_indices(),
            "W": W,
            "H": H,
        }


def _corner_visibility(scene: dict) -> list[tuple[float, float]]:
    """Per corner node: (xy distance to the nearest cloud point, that point's height - the node's)."""
    nd, cl = scene["nodes"], scene["cloud"]
    tree = cKDTree(cl[:, :2])
    out = []
    for c in scene["corners"]:
        d, j = tree.query(nd[c, :2])
        out.append((float(d), float(cl[j, 2] - nd[c, 2])))
    return out


# CI: the demo size on seeds 0-4 and every test size on seed 0; the other 8 scenes are slow (10 s each)
_CORNER_CASES = [
    pytest.param(size, seed, marks=() if size == "68x42" or seed == 0 else pytest.mark.slow)
    for size in SIZES
    for seed in range(5)
]


@pytest.mark.parametrize("size,seed", _CORNER_CASES)
def test_four_corners_are_seen_on_top(size, seed):
    vis = _corner_visibility(_scene(size, seed))
    for k, (dxy, dz) in enumerate(vis):
        assert dxy < SEEN_XY_M, (size, seed, k, vis)
        assert abs(dz) < ON_TOP_Z_M, (size, seed, k, vis)  # the top-most cloth there is the corner's


@pytest.mark.parametrize("seed", range(5))
def test_crumpled_not_balled(seed):
    """Crumpled: coverage < 0.8 (a fifth of the towel or more lies in ridges and fold-overs).
    Not balled: coverage > 0.5 (dropped from 0.5 m onto a sphere, the towel balls to ~0.3), and the
    corners stay spread -- the closest two at least H/2 apart, the farthest two at least 0.75 W (a
    heap a person balled would gather its corners within a few cm of each other)."""
    s = _scene("68x42", seed)
    assert 0.5 < s["coverage"] < 0.8, s["coverage"]
    C = s["nodes"][list(s["corners"]), :2]
    d = np.linalg.norm(C[:, None] - C[None], axis=-1)[np.triu_indices(4, 1)]
    assert d.min() > 0.5 * s["H"], d
    assert d.max() > 0.75 * s["W"], d


def _heap_frame(cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What the cloud shows of the heap: its xy centroid and its principal axis (pointing +x)."""
    xy = cloud[:, :2]
    c = xy.mean(0)
    w, U = np.linalg.eigh(np.cov((xy - c).T))
    a = U[:, -1] * np.sign(U[0, -1] or 1.0)
    return c, np.array([a, [-a[1], a[0]]])


#: Tolerance of (c): the grasp points, in the heap's frame, lie within this of their mean over the
#: demos. The demos differ in bump layout and yaw (+-30 deg); in the frame the cloud shows the same
#: corner lands within a few cm (docs/worlds.md, "Towel: how its choices were found").
GRASP_AGREE_M = 0.08


@pytest.mark.slow
def test_teacher_grasps_the_same_corners_in_every_demo():
    rel, nodes = [], []
    for k in range(5):
        s = demo_seed(0, k)
        with TowelWorld({}, seed=s) as w:
            plan = towel_straighten_plan(w, s)
            idx = plan.meta["grasp_nodes"]
            assert tuple(idx) == near_edge_corners(w)
            c, R = _heap_frame(w.cloud())
            g = np.asarray(plan.meta["grasp_points_m"])[:, :2]
            rel.append((g - c) @ R.T)
            nodes.append(tuple(idx))
    assert len(set(nodes)) == 1, nodes  # the same two corner nodes, left hand on the left one
    nx = round(0.68 / 0.04) + 1
    assert nodes[0] == (0, nx - 1)  # row 0: the long edge that faces the robot
    rel = np.asarray(rel)  # (5, 2 arms, 2)
    dev = np.linalg.norm(rel - rel.mean(0), axis=-1)
    assert dev.max() < GRASP_AGREE_M, dev


def _teacher_reach_error(stage: str, k: int) -> tuple[float, float]:
    """Largest distance (m) between the towel teacher's plan for demo ``k`` of master seed 0 and the
    fingertips the joint-space IK reaches on the parked Pandas (fingers down, the studies' execution):
    per-step IK (``smooth_s=0``: is every target inside the workspace?) and the executed, smoothed
    trajectory (its lag behind the fast reach)."""
    import math

    import pybullet as p

    from lfd.sim.deformable import make_world, teacher_plan
    from lfd.sim.joint_execution import joint_trajectory, panda_arms_of

    s = demo_seed(0, k)
    with make_world("towel", {"mode": "panda"}, s, stage) as w:
        plan = teacher_plan("towel", w, s, None, stage)
        arms = panda_arms_of(w)
        q0, _ = arms.joint_state()
        down = np.asarray(p.getQuaternionFromEuler([math.pi, 0, 0]))
        quat = np.broadcast_to(down, plan.pos_m.shape[:2] + (4,))
        errs = [
            joint_trajectory(arms, plan.pos_m, quat, plan.t_s, q0, return_info=True, tol_m=10.0, **kw)[1][
                "max_fk_error_m"
            ]
            for kw in ({"smooth_s": 0.0}, {})
        ]
    return errs[0], errs[1]


_REACH_CASES = [
    pytest.param(stage, k, marks=() if k == 0 else pytest.mark.slow)
    for stage in ("straighten", "fold")
    for k in range(5)
]


@pytest.mark.parametrize("stage,k", _REACH_CASES)
def test_teacher_plans_lie_inside_the_parked_arms_workspace(stage, k):
    """The arms park where the demonstrated task lies inside their fingers-down workspace
    (docs/worlds.md, "Towel: how its choices were found"). Every target is reached by per-step
    IK to 1 mm (measured: 10 um), and the executed, smoothed trajectory stays inside the 2 cm
    (``joint_trajectory``'s ``tol_m``) beyond which its lag is logged: its ~15 ms band lags the fast
    reach by up to ~1 cm (measured 10.1 mm on straighten demo 2)."""
    ik_err, smoothed_err = _teacher_reach_error(stage, k)
    assert ik_err < 1e-3
    assert smoothed_err < 0.02


def test_the_robot_parks_for_a_plan_beyond_its_reach():
    """A mobile robot places its base for the plan it will execute (TowelWorld.park_for_plan): a demo's
    own plan keeps the default placement; the same plan carried 20 cm further out (TPS-RPM puts warped
    lays up to 13 cm beyond the demos'), 5.8 cm out of reach from there, is reached after the bases
    drive towards the towel."""
    import math

    import pybullet as p

    from lfd.sim.deformable import make_world, teacher_plan
    from lfd.sim.joint_execution import joint_trajectory, panda_arms_of

    s = demo_seed(0, 0)
    with make_world("towel", {"mode": "panda"}, s, "straighten") as w:
        plan = teacher_plan("towel", w, s, None, "straighten")
        assert w.park_for_plan(plan.pos_m) == {
            "park_shift_y_m": 0.0,
            "park_shift_x_m": 0.0,
            "park_ik_error_m": pytest.approx(0.0, abs=0.01),
        }
        far = plan.pos_m + [0.0, 0.20, 0.0]
        arms = panda_arms_of(w)
        q0, _ = arms.joint_state()
        quat = np.broadcast_to(np.asarray(p.getQuaternionFromEuler([math.pi, 0, 0])), far.shape[:2] + (4,))
        _, info = joint_trajectory(arms, far, quat, plan.t_s, q0, tol_m=10.0, smooth_s=0.0, return_info=True)
        assert info["max_fk_error_m"] > 0.02  # out of reach from the default placement
        bases0 = np.array([p.getBasePositionAndOrientation(b, physicsClientId=w.cid)[0] for b in w.robot.ids])
        park = w.park_for_plan(far)
        bases1 = np.array([p.getBasePositionAndOrientation(b, physicsClientId=w.cid)[0] for b in w.robot.ids])
        assert park["park_shift_y_m"] > 0 and park["park_ik_error_m"] <= 0.01
        np.testing.assert_allclose(bases1[:, 1] - bases0[:, 1], park["park_shift_y_m"], atol=1e-6)
        arms = panda_arms_of(w)  # remounted
        q0, _ = arms.joint_state()
        _, info = joint_trajectory(arms, far, quat, plan.t_s, q0, tol_m=10.0, smooth_s=0.0, return_info=True)
        assert info["max_fk_error_m"] <= 0.01


# ------------------------------------------------------------------------------------------------
# the teacher acts in the towel's frame: a towel turned by 30 deg gets the demonstration turned by 30 deg
# ------------------------------------------------------------------------------------------------
TURN_RAD = np.deg2rad(30.0)
#: Tolerance of the turned plan (m): the brief of the demonstrator, "within 1 cm".
TURN_TOL_M = 0.01


def _Rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _assert_plan_turned(p0, p1, R, from_t_s=0.0):
    """Plan ``p1`` is plan ``p0`` turned by ``R``: grasp points and path (from ``from_t_s`` on) within
    TURN_TOL_M, the outward force and the compliance (stiffness matrices) turned with them."""
    np.testing.assert_array_equal(p0.t_s, p1.t_s)
    g0, g1 = np.asarray(p0.meta["grasp_points_m"]), np.asarray(p1.meta["grasp_points_m"])
    assert np.linalg.norm(g0 @ R.T - g1, axis=1).max() < TURN_TOL_M
    sel = p0.t_s >= from_t_s
    dev = np.linalg.norm(p0.pos_m[sel] @ R.T - p1.pos_m[sel], axis=-1)
    assert dev.max() < TURN_TOL_M, dev.max()
    np.testing.assert_allclose(p0.force_N[sel] @ R.T, p1.force_N[sel], atol=0.05)
    np.testing.assert_allclose(R @ p0.Kp[sel] @ R.T, p1.Kp[sel], atol=1.0)  # N/m, of 1500


def test_teacher_plan_turns_with_a_turned_flat_towel():
    """The same flat towel built at yaw 0 and turned by 30 deg about the vertical through its centre
    (``TowelWorld(yaw_rad=...)``): the teacher's grasps and its path from the grasp on turn by 30 deg
    (the reach starts where the robot's hands are, which do not turn)."""
    plans = []
    for yaw in (0.0, TURN_RAD):
        with TowelWorld({"crumple": False}, seed=0, yaw_rad=yaw) as w:
            plans.append(towel_straighten_plan(w, 0))
    t_grasp = plans[0].t_s[np.argmax(plans[0].grip[:, 0] > 0)]
    _assert_plan_turned(plans[0], plans[1], _Rz(TURN_RAD), from_t_s=t_grasp)


class _TurnedView:
    """The world as seen turned by ``a`` about the vertical through the origin: its cloth and the
    robot's hands turned, everything else (sizes, mass, mesh) the world's own."""

    def __init__(self, world, a):
        self._w, self._R = world, _Rz(a)
        outer = self

        class _Robot:
            mass = world.robot.mass

            @staticmethod
            def ee_pose():
                pos, quat = world.robot.ee_pose()
                return pos @ outer._R.T, quat

        self.robot = _Robot()

    def nodes(self):
        return self._w.nodes() @ self._R.T

    def __getattr__(self, name):
        return getattr(self._w, name)


def test_teacher_plan_turns_with_a_turned_crumpled_towel():
    """A crumpled towel (seed 0, 68 x 42 cm) seen turned by 30 deg gets the same demonstration turned
    by 30 deg, reach included: the teacher reads the towel's frame from its corners, not from the
    robot's axes or the seed. (PyBullet does not crumple a turned towel into the turned heap -- its
    rigid-cloth contacts use an axis-aligned distance field -- so the scene is turned as seen.)"""
    with TowelWorld({}, seed=0) as w:
        p0 = towel_straighten_plan(w, 0)
        p1 = towel_straighten_plan(_TurnedView(w, TURN_RAD), 0)
    assert p1.meta["towel_yaw_rad"] == pytest.approx(p0.meta["towel_yaw_rad"] + TURN_RAD, abs=1e-9)
    _assert_plan_turned(p0, p1, _Rz(TURN_RAD))
