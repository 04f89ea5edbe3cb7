"""The rope carries tension like a rope, grasps slip at the grip limit, the hands stall at the arm's limit.

Independent facts: a rope pulled by 150 N (three times the arm's force limit) keeps its length within
5 % and no joint opens; a grasp transmits the Franka Hand's grip force times friction and no more;
the hands' mass and force limit are the Panda's, re-measured from PyBullet's model of the arm.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from lfd.sim.params import GRIP_SLIP_FORCE_N, PANDA_CARTESIAN_MASS_KG, PANDA_MAX_FORCE_N
from lfd.sim.robot import FloatingGrippers, PandaTaskSpace, panda_cartesian_inertia, panda_force_limit
from lfd.sim.rope import RopeWorld


def _tip(world, seg, sign):
    x, q = p.getBasePositionAndOrientation(world.segments[seg], physicsClientId=world.cid)
    R = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)
    return np.asarray(x) + sign * R[:, 2] * world.L / 2


@pytest.mark.parametrize("length_m", [1.3, 2.0])
def test_rope_pulled_with_150_N_keeps_its_length(length_m):
    w = RopeWorld({"length_m": length_m, "settle_s": 0.1}, seed=0, build_knot=False)
    try:
        L0 = w.metrics()["length_m"]
        cid = w.cid
        fix = p.createConstraint(
            w.segments[0],
            -1,
            -1,
            -1,
            p.JOINT_POINT2POINT,
            [0, 0, 0],
            [0, 0, -w.L / 2],
            _tip(w, 0, -1).tolist(),
            physicsClientId=cid,
        )
        p.changeConstraint(fix, maxForce=1e4, physicsClientId=cid)
        axis = _tip(w, len(w.segments) - 1, 1) - _tip(w, 0, -1)
        axis[2] = 0
        axis /= np.linalg.norm(axis)
        worst_gap, worst_len, F = 0.0, 0.0, 150.0
        hold = w.robot.ee_pose()[0]
        for i in range(1500):
            f = F * min(1.0, i / 300)
            tip = _tip(w, len(w.segments) - 1, 1)
            p.applyExternalForce(
                w.segments[-1], -1, (f * axis).tolist(), tip.tolist(), p.WORLD_FRAME, physicsClientId=cid
            )
            w.robot.step(hold, np.zeros((2, 3)), np.zeros((2, 3)), 1500.0, 200.0)
            if i % 50 == 0 or i == 1499:
                nd = w.nodes()
                worst_len = max(worst_len, float(np.linalg.norm(np.diff(nd, axis=0), axis=1).sum()) / L0 - 1)
                worst_gap = max(worst_gap, (w.stretch_ratio() - 1) * w.L)
        assert np.all(np.isfinite(w.nodes()))
        assert worst_len < 0.05, f"rope of {length_m} m stretched {100 * worst_len:.1f} % under {F} N"
        # no joint opens: every gap stays below the world's own divergence limit (20 % of a segment)
        assert worst_gap < (w.params["max_stretch_ratio"] - 1) * w.L, f"a joint opened by {1e3 * worst_gap:.1f} mm"
    finally:
        w.close()


def test_grasp_slips_at_the_grip_limit_and_is_recorded():
    """A hand pulling a rope whose far end is fixed: the rope slips out near the grip limit, no failure."""
    w = RopeWorld({"length_m": 1.3, "settle_s": 0.1}, seed=0, build_knot=False)
    try:
        cid = w.cid
        fix = p.createConstraint(
            w.segments[0],
            -1,
            -1,
            -1,
            p.JOINT_POINT2POINT,
            [0, 0, 0],
            [0, 0, -w.L / 2],
            _tip(w, 0, -1).tolist(),
            physicsClientId=cid,
        )
        p.changeConstraint(fix, maxForce=1e4, physicsClientId=cid)
        end = w.nodes()[-1]
        start, _ = w.robot.ee_pose()
        tgt = start.copy()
        tgt[1] = end
        for _ in range(600):  # move hand 1 to the end and grasp it
            w.robot.step(tgt, np.zeros((2, 3)), np.zeros((2, 3)), 1500.0, 200.0)
        assert w.grasp(1)
        out = end + np.array([-0.3, 0, 0.02])  # 30 cm beyond the rope: the spring asks far more than 42 N
        for i in range(1500):
            tgt[1] = end + (out - end) * min(1.0, i / 500)
            w.robot.step(tgt, np.zeros((2, 3)), np.zeros((2, 3)), 1500.0, 200.0)
            w.handle_slips()
        o = w.outcomes()
        assert o["slipped"] == 1.0
        assert 0.8 * GRIP_SLIP_FORCE_N <= o["slip_force_N"] <= 1.1 * GRIP_SLIP_FORCE_N
        assert w.robot.grasps[1] is None
        assert w.stretch_ratio() < 1.05  # the rope held; the grip gave way
    finally:
        w.close()


def test_force_limit_saturates_and_is_counted():
    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=1e-3, physicsClientId=cid)
        r = FloatingGrippers(cid, [[0, 0, 0.5]], 1e-3)
        far = np.array([[1.0, 0, 0.5]])  # 1 m away at 1500 N/m: 1500 N asked
        r.step(far, np.zeros((1, 3)), np.zeros((1, 3)), 1500.0, 200.0)
        assert np.linalg.norm(r.last_force) == pytest.approx(PANDA_MAX_FORCE_N, rel=1e-9)
        assert r.saturated_steps[0] == 1
        near = np.array([[0.001, 0, 0.5]])
        r.step(near, np.zeros((1, 3)), np.zeros((1, 3)), 1500.0, 200.0)
        assert r.saturated_steps[0] == 1
    finally:
        p.disconnect(cid)


def test_stable_pd_is_stable_where_explicit_pd_is_not():
    """Kv dt / m = 10: explicit PD on this body explodes; the stable-PD drive settles."""
    dt, m, kp, kv = 1e-3, 0.01, 1e4, 100.0
    # explicit PD with semi-implicit Euler: [e', u'] = A [e, u] (u = dt v); unstable (spectral radius > 1)
    a, c = kp * dt**2 / m, kv * dt / m
    A = np.array([[1 - a, -(1 - c)], [a, 1 - c]])
    assert max(abs(np.linalg.eigvals(A))) > 1.0
    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=dt, physicsClientId=cid)
        r = FloatingGrippers(cid, [[0, 0, 0.5]], dt, mass_kg=m, max_force_N=math.inf)
        tgt = np.array([[0.02, 0, 0.5]])
        for _ in range(500):
            r.step(tgt, np.zeros((1, 3)), np.zeros((1, 3)), kp, kv)
        pos, _ = r.ee_pose()
        assert np.all(np.isfinite(pos)) and abs(pos[0, 0] - 0.02) < 2e-3
    finally:
        p.disconnect(cid)


def test_hand_mass_and_force_limit_are_the_pandas():
    """Re-measure the Panda's Cartesian inertia and force limit at the rope study's start poses."""
    cid = p.connect(p.DIRECT)
    try:
        arms = PandaTaskSpace(
            cid,
            np.array([[-0.7, -0.55, 0], [0.7, -0.55, 0]]),
            [math.pi / 2] * 2,
            np.array([[-0.65, 0.0, 0.09], [0.65, 0.0, 0.09]]),
            1e-3,
        )
        q, _ = arms.arms.joint_state()
        for k in range(2):
            J = arms.arms.jacobian(k, q[k])
            lam = panda_cartesian_inertia(cid, arms.ids[k], q[k], J)
            ev = np.linalg.eigvalsh(lam)
            assert ev.min() <= PANDA_CARTESIAN_MASS_KG <= ev.max()
            assert abs(np.trace(lam) / 3 - PANDA_CARTESIAN_MASS_KG) < 1.0
            worst, median = panda_force_limit(J)
            assert PANDA_MAX_FORCE_N <= worst <= 1.2 * PANDA_MAX_FORCE_N
    finally:
        p.disconnect(cid)
