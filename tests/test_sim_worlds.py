"""Tests of the PyBullet worlds (issue 6): build, stability, teachers, metrics, clouds, seeds.

Long full-size episodes are marked ``slow``; CI runs short versions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybullet")

from lfd.data import load_demo  # noqa: E402
from lfd.sim import deformable  # noqa: E402
from lfd.sim.pybullet_util import SimulationDiverged, segment_polyline_distance  # noqa: E402
from lfd.sim.rope import RopeWorld, loop_diameter, rope_metrics, rope_teacher_plan  # noqa: E402
from lfd.sim.world import ControllerPlan, execute_plan  # noqa: E402


def _truncate(plan: ControllerPlan, t_end: float) -> ControllerPlan:
    k = int(np.searchsorted(plan.t_s, t_end)) + 1
    q = None if plan.quat_xyzw is None else plan.quat_xyzw[:k]
    return ControllerPlan(plan.t_s[:k], plan.pos_m[:k], plan.vel_m_s[:k], plan.force_N[:k], plan.Kp[:k],
                          plan.Kv[:k], plan.grip[:k], plan.stage[:k], q)


# ----------------------------------------------------------------------------------------------
# rope
# ----------------------------------------------------------------------------------------------
def test_rope_metrics_straight_rope():
    nodes = np.c_[np.linspace(0, 1.3, 66), np.zeros(66), np.full(66, 0.005)]
    m = rope_metrics(nodes, 0.005)
    assert m["n_crossings"] == 0 and m["knotted"] == 0
    assert math.isinf(m["loop_diameter_m"])
    assert m["length_m"] == pytest.approx(1.3)
    assert m["end_distance_m"] == pytest.approx(1.3)


@pytest.mark.parametrize("D", [0.05, 0.1, 0.2])
def test_rope_metrics_circular_loop(D):
    # tail in, one full circle of diameter D, tail out crossing the entry tail
    th = np.linspace(-np.pi / 2, 1.5 * np.pi, 200)
    circ = np.c_[D / 2 * np.cos(th), D / 2 + D / 2 * np.sin(th)]
    tail_in = np.c_[np.linspace(-0.5, -0.02, 30), np.linspace(-0.02, 0.0, 30)]
    tail_out = np.c_[np.linspace(0.02, 0.5, 30), np.linspace(0.0, -0.02, 30)]
    xy = np.vstack([tail_in, circ, tail_out])
    nodes = np.c_[xy, np.zeros(len(xy))]
    dia, n = loop_diameter(nodes, 0.005)
    assert n >= 1
    assert dia == pytest.approx(D - 0.02, abs=0.006)


def test_rope_metrics_tight_loop_is_zero():
    th = np.linspace(-np.pi / 2, 1.5 * np.pi, 12)
    D = 0.018  # centre-line diameter below 2 rope diameters: closed on the strand
    circ = np.c_[D / 2 * np.cos(th), D / 2 + D / 2 * np.sin(th)]
    xy = np.vstack([np.c_[np.linspace(-0.3, -0.01, 10), np.linspace(-0.01, 0, 10)], circ,
                    np.c_[np.linspace(0.01, 0.3, 10), np.linspace(0, -0.01, 10)]])
    dia, n = loop_diameter(np.c_[xy, np.zeros(len(xy))], 0.005)
    assert n >= 1 and dia == 0.0


def test_rope_world_builds_and_is_stable():
    with RopeWorld({"settle_s": 0.3}, seed=0, build_knot=False) as w:
        assert len(w.segments) == 65
        nd = w.nodes()
        assert np.all(np.abs(nd[:, 2] - w.r) < 0.003)  # lying on the table
        assert w.stretch_ratio() < 1.02
        m = w.metrics()
        assert m["knotted"] == 0 and m["length_m"] == pytest.approx(1.3, rel=0.01)


def test_rope_unknown_param_raises():
    with pytest.raises(ValueError, match="lenght_m"):
        RopeWorld({"lenght_m": 1.3})
    with pytest.raises(ValueError, match="bogus"):
        deformable.synthesize("rope", {"bogus": 1}, 0, 1, "/tmp/never")


def test_rope_knot_world_cloud_matches_state():
    with RopeWorld({}, seed=1) as w:
        m = w.metrics()
        assert m["knotted"] == 1 and m["n_crossings"] >= 3
        assert 0.05 < m["loop_diameter_m"] < 0.2
        cloud = w.cloud()
        assert cloud.shape[0] > 200
        d = segment_polyline_distance(cloud, w.nodes())
        # points lie on the rope surface: ~radius (5 mm) from the centre line
        assert np.mean(d) < 0.008
        assert np.percentile(d, 95) < 0.012


def test_divergence_is_detected_with_parameters_named():
    with RopeWorld({"settle_s": 0.0}, seed=0, build_knot=False) as w:
        pos, _ = w.robot.ee_pose()
        with pytest.raises(SimulationDiverged, match=r"dt=.*Kv"):
            for i in range(2000):
                w.robot.step(pos + 0.1, np.zeros_like(pos), np.zeros_like(pos), 5e4, 2e3)
                if i % 10 == 0:
                    w.check()


def test_rope_seeds_differ_and_reproduce():
    firsts = []
    for s in range(5):
        with RopeWorld({"settle_s": 0.0}, seed=s) as w:
            firsts.append(w.nodes())
    for a in range(5):
        for b in range(a + 1, 5):
            assert np.abs(firsts[a] - firsts[b]).max() > 1e-3
    with RopeWorld({"settle_s": 0.0}, seed=3) as w:
        assert np.array_equal(w.nodes(), firsts[3])
    recs = []
    for _ in range(2):
        with RopeWorld({"settle_s": 0.1}, seed=3) as w:
            plan = _truncate(rope_teacher_plan(w, 3), 0.3)
            ch, _ = execute_plan(w, plan)
            recs.append((ch, w.nodes()))
    assert np.array_equal(recs[0][0]["pos_m"], recs[1][0]["pos_m"])
    assert np.array_equal(recs[0][1], recs[1][1])


@pytest.fixture(scope="module")
def rope_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("rope")
    paths = deformable.synthesize("rope", {}, seed=0, n_demos=1, out_dir=out)
    return out, paths


def test_rope_teacher_tightens_knot(rope_demo):
    out, paths = rope_demo
    d = load_demo(paths[0], kind="rope")
    before, after = d.meta["metrics_before"], d.meta["metrics_after"]
    assert after["knotted"] == 1
    assert after["loop_diameter_m"] < 0.5 * before["loop_diameter_m"]
    assert after["tension_N"] > 1.0
    assert d["pos_m"].shape[1:] == (2, 3) and d["quat_xyzw"].shape[1:] == (2, 4)
    assert set(np.unique(d["stage"])) == {0, 1}
    assert d["cloud_m"].shape[1] == 3 and (out / "cloud_0.ply").exists()
    # force-driven pull: the recorded end-effector forces point outward
    f_end = d["force_N"][-1]
    assert np.linalg.norm(f_end, axis=1).min() > 1.0


def test_plot_demos(rope_demo, tmp_path):
    _, paths = rope_demo
    png = deformable.plot_demos(paths, tmp_path / "rope.png")
    assert png.exists() and png.stat().st_size > 10_000


def test_run_episode_replays_demo(rope_demo):
    _, paths = rope_demo
    d = load_demo(paths[0])
    plan = deformable.plan_from_demo(d, Kp=1500.0, with_force=True)
    res = deformable.run_episode("rope", {}, d.meta["demo_seed"], plan)
    assert res["knotted"] == 1
    assert res["loop_diameter_m"] < res["initial_loop_diameter_m"]


@pytest.mark.slow
def test_rope_five_demos_differ_and_reproduce(tmp_path):
    a = deformable.synthesize("rope", {}, seed=7, n_demos=5, out_dir=tmp_path / "a")
    b = deformable.synthesize("rope", {}, seed=7, n_demos=2, out_dir=tmp_path / "b")
    da = [load_demo(x) for x in a]
    db = [load_demo(x) for x in b]
    for k in range(2):
        assert np.array_equal(da[k]["pos_m"], db[k]["pos_m"])
        assert np.array_equal(da[k]["cloud_m"], db[k]["cloud_m"])
    for i in range(5):
        assert da[i].meta["metrics_after"]["loop_diameter_m"] < da[i].meta["metrics_before"]["loop_diameter_m"]
        for j in range(i + 1, 5):
            n = min(da[i].n_samples, da[j].n_samples)
            assert np.abs(da[i]["pos_m"][:n] - da[j]["pos_m"][:n]).max() > 1e-3


# ----------------------------------------------------------------------------------------------
# whiteboard
# ----------------------------------------------------------------------------------------------
from lfd.sim.whiteboard import WhiteboardWorld, erased_fraction, whiteboard_teacher_plan  # noqa: E402


def test_whiteboard_metrics_handmade():
    ink0 = np.zeros((10, 10))
    ink0[2:5, 3:8] = 1.0
    assert erased_fraction(ink0, ink0) == 0.0
    assert erased_fraction(ink0, np.zeros_like(ink0)) == 1.0  # clean board
    half = ink0.copy()
    half[2:5, 3:8] = 0.5
    assert erased_fraction(ink0, half) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="no ink"):
        erased_fraction(np.zeros((3, 3)), np.zeros((3, 3)))


def test_whiteboard_builds_presses_and_is_stable():
    with WhiteboardWorld({}, seed=0) as w:
        assert w.ink0.sum() > 100
        cloud = w.cloud()
        assert cloud.shape[1] == 3 and np.allclose(cloud[:, 2], 0.0)
        pos, quat0 = w.robot.ee_pose()
        target = np.array([[pos[0, 0], pos[0, 1], w.eraser_half[2]]])
        fns = []
        for i in range(1500):
            w.robot.step(target, np.zeros((1, 3)), np.array([[0, 0, -6.0]]), np.diag([1500, 1500, 100.0]), 20.0)
            w.post_step(i)
            if i > 1000:
                fns.append(w.normal_force())
        w.check()
        _, quat = w.robot.ee_pose()
        assert np.mean(fns) == pytest.approx(6.0, abs=0.3)  # measured Fn = commanded press
        assert abs(abs(quat[0] @ quat0[0]) - 1) < 1e-4  # stays flat


def test_whiteboard_teacher_erases_and_kinematic_replay_erases_less():
    with WhiteboardWorld({}, seed=2) as w:
        plan = whiteboard_teacher_plan(w, 2)
        ch, info = execute_plan(w, plan)
        m = w.metrics()
    assert m["erased_fraction"] > 0.6
    assert m["mean_normal_force_N"] > 4.0
    assert set(np.unique(ch["stage"])) == {0, 1}
    from lfd.data import Demo

    d = Demo("whiteboard", {**ch, "cloud_m": np.zeros((3, 3))}).validate()
    res = deformable.run_episode("whiteboard", {}, 2, deformable.plan_from_demo(d, Kp=1500.0))
    assert res["erased_fraction"] < m["erased_fraction"] - 0.2


def test_whiteboard_seeds_differ_and_reproduce():
    inks = []
    for s in range(5):
        with WhiteboardWorld({}, seed=s) as w:
            inks.append(w.ink0.copy())
    for a in range(5):
        for b in range(a + 1, 5):
            assert not np.array_equal(inks[a], inks[b])
    out = []
    for _ in range(2):
        with WhiteboardWorld({}, seed=4) as w:
            ch, _ = execute_plan(w, _truncate(whiteboard_teacher_plan(w, 4), 2.0))
            out.append((ch["pos_m"], w.ink.copy()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
