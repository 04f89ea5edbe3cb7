"""Tests of the PyBullet worlds: build, stability, teachers, metrics, clouds, seeds.

Long full-size episodes are marked ``slow``; CI runs short versions.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

pytest.importorskip("pybullet")

from lfd.control.plan import ControllerPlan
from lfd.data import load_demo  # noqa: E402
from lfd.sim import deformable  # noqa: E402
from lfd.sim.errors import SimulationDiverged
from lfd.sim.pybullet_util import segment_polyline_distance
from lfd.sim.rope import RopeWorld, knot_crossings, loop_diameter, overhand_knot_curve, rope_metrics, rope_teacher_plan  # noqa: E402
from lfd.sim.world import execute_plan
from lfd.tasks import demo_seed


def _truncate(plan: ControllerPlan, t_end: float) -> ControllerPlan:
    k = int(np.searchsorted(plan.t_s, t_end)) + 1
    q = None if plan.quat_xyzw is None else plan.quat_xyzw[:k]
    return ControllerPlan(
        plan.t_s[:k],
        plan.pos_m[:k],
        plan.vel_m_s[:k],
        plan.force_N[:k],
        plan.Kp[:k],
        plan.Kv[:k],
        plan.grip[:k],
        plan.stage[:k],
        q,
    )


# ----------------------------------------------------------------------------------------------
# rope
# ----------------------------------------------------------------------------------------------
ROPE_SHORT = {"reach_s": 0.6, "tighten_s": 1.5}  # CI: a quicker (still complete) demonstration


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
    xy = np.vstack(
        [
            np.c_[np.linspace(-0.3, -0.01, 10), np.linspace(-0.01, 0, 10)],
            circ,
            np.c_[np.linspace(0.01, 0.3, 10), np.linspace(0, -0.01, 10)],
        ]
    )
    dia, n = loop_diameter(np.c_[xy, np.zeros(len(xy))], 0.005)
    assert n >= 1 and dia == 0.0


def _curl(start, D=0.05):
    """A tail leaving ``start`` along +x with one full curl of diameter D (a twist, one crossing)."""
    th = np.linspace(-np.pi / 2, 1.5 * np.pi, 40)
    circ = np.c_[0.2 + D / 2 * np.cos(th), D / 2 + D / 2 * np.sin(th)]
    lead_in = np.c_[np.linspace(0.0, 0.18, 10), np.linspace(-0.01, 0.0, 10)]
    lead_out = np.c_[np.linspace(0.22, 0.4, 10), np.linspace(0.0, -0.01, 10)]
    return np.asarray(start)[None, :2] + np.vstack([lead_in, circ, lead_out]) + [0.0, 0.01]


def test_rope_loop_ignores_a_curl_in_a_dragged_tail():
    # A tail dragged by one hand can curl over itself far from the knot (a twist with
    # one crossing that no other crossing interleaves): the knot's loop is unchanged.
    knot = overhand_knot_curve(1.3, 0.03, 0.01, None, 0.02)
    base, n0 = loop_diameter(knot, 0.005)
    assert n0 == 3 and 0.05 < base < 0.15
    tail = _curl(knot[0])[::-1]  # runs in from far out, ends at the first node
    xy = np.vstack([tail[:-1], knot[:, :2]])
    nodes = np.c_[xy, np.zeros(len(xy))]
    dia, n = loop_diameter(nodes, 0.005)
    assert n == 4
    assert dia == pytest.approx(base, abs=1e-9)
    assert len(knot_crossings(nodes)) == 3


def test_rope_loop_ignores_a_tail_laid_across_the_other():
    # The last tail bent back across the first tail, far out: its crossing's interval holds
    # the whole knot (nested, not interleaved), so the loop is the knot's.
    knot = overhand_knot_curve(1.3, 0.03, 0.01, None, 0.02)
    base, _ = loop_diameter(knot, 0.005)
    x0, y0 = knot[-1, :2]
    back = np.c_[np.linspace(x0, x0 - 0.1, 6), np.full(6, y0)]
    up = np.c_[np.full(6, x0 - 0.1), np.linspace(y0, y0 - 0.3, 6)]
    across = np.c_[np.linspace(x0 - 0.1, knot[0, 0] - 0.1, 30), np.full(30, y0 - 0.3)]
    down = np.c_[np.full(8, knot[0, 0] - 0.1), np.linspace(y0 - 0.3, y0 + 0.1, 8)]
    xy = np.vstack([knot[:, :2], back[1:], up[1:], across[1:], down[1:]])
    nodes = np.c_[xy, np.zeros(len(xy))]
    dia, n = loop_diameter(nodes, 0.005)
    assert n == 4
    assert dia == pytest.approx(base, abs=1e-9)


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
    """A world made too coarse for its load (one solver pass of 5 iterations, 300 N on a rope end) stretches
    its chain past the limit: the check raises and names the numbers to change."""
    import pybullet as p

    with RopeWorld({"settle_s": 0.0, "substeps": 1, "solver_iterations": 5}, seed=0, build_knot=False) as w:
        pos, _ = w.robot.ee_pose()
        with pytest.raises(SimulationDiverged, match=r"dt=.*substeps=1.*solver_iterations=5"):
            for i in range(2000):
                x, _ = p.getBasePositionAndOrientation(w.segments[-1], physicsClientId=w.cid)
                p.applyExternalForce(w.segments[-1], -1, [-300.0, 0, 0], x, p.WORLD_FRAME, physicsClientId=w.cid)
                w.robot.step(pos, np.zeros_like(pos), np.zeros_like(pos), 1500.0, 200.0)
                if i % 10 == 0:
                    w.check()


def test_rope_seeds_differ_and_reproduce():
    firsts = []
    for s in range(5):
        with RopeWorld({"settle_s": 0.0}, seed=s) as w:
            firsts.append(w.nodes())
    for a in range(5):
        for b in range(a + 1, 5):
            n = min(len(firsts[a]), len(firsts[b]))  # exact-chord building may drop the last segment
            assert np.abs(firsts[a][:n] - firsts[b][:n]).max() > 1e-3
    # 1.3 m of 2 cm segments; exact-chord building cuts the knot's sharp bends and can drop up to two
    # segments (<= 3 % of the length; a known limitation)
    assert all(64 <= len(f) <= 66 for f in firsts)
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
    paths = deformable.synthesize("rope", ROPE_SHORT, seed=0, n_demos=1, out_dir=out)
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
    from lfd.plots.deformable import plot_demos

    png = plot_demos(paths, tmp_path / "rope.png")
    assert png.exists() and png.stat().st_size > 10_000


def test_run_episode_replays_demo(rope_demo):
    _, paths = rope_demo
    d = load_demo(paths[0])
    plan = deformable.plan_from_demo(d, Kp=1500.0, with_force=True)
    res = deformable.run_episode("rope", ROPE_SHORT, d.meta["demo_seed"], plan)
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


# ----------------------------------------------------------------------------------------------
# towel (CI uses a 36 x 24 cm towel; the paper's 68 x 42 cm one runs under -m slow)
# ----------------------------------------------------------------------------------------------
from lfd.sim.towel import TowelWorld, coverage_raster, grid_mesh, towel_teacher_plan  # noqa: E402

SMALL_TOWEL = {"width_m": 0.36, "height_m": 0.24}


def test_towel_coverage_handmade():
    V, F, nx, ny = grid_mesh(0.68, 0.42, 0.03)
    assert nx * ny == 360
    assert coverage_raster(V, F, 0.68 * 0.42) == pytest.approx(1.0, abs=0.01)
    folded = V.copy()
    folded[folded[:, 1] > 0, 1] *= -1  # fold the top half onto the bottom half
    assert coverage_raster(folded, F, 0.68 * 0.42) == pytest.approx(0.5, abs=0.02)
    heap = V * np.array([0.3, 0.3, 1.0])
    assert coverage_raster(heap, F, 0.68 * 0.42) == pytest.approx(0.09, abs=0.01)


def test_flat_towel_is_stable():
    with TowelWorld({**SMALL_TOWEL, "crumple": False}, seed=0) as w:
        w.settle(0.4)
        nd = w.nodes()
        assert nd[:, 2].max() < 0.01
        assert w.metrics()["coverage"] == pytest.approx(1.0, abs=0.02)


@pytest.fixture(scope="module")
def small_towel_run():
    with TowelWorld(SMALL_TOWEL, seed=0) as w:
        nodes0 = w.nodes()
        cloud = w.cloud()
        before = w.metrics()
        ch, info = execute_plan(w, towel_teacher_plan(w, 0))
        after = w.metrics()
        tris = w.tris
    return dict(nodes0=nodes0, cloud=cloud, before=before, after=after, ch=ch, tris=tris)


def test_towel_crumpled_and_teacher_runs_every_stage(small_towel_run):
    r = small_towel_run
    # the corner-visible crumple: crumpled means coverage < 0.8 (tests/test_towel_scenes.py)
    assert r["before"]["coverage"] < 0.8
    assert set(np.unique(r["ch"]["stage"])) == {0, 1, 2, 3}


@pytest.mark.xfail(
    reason="on the 36 x 24 cm CI towel the teacher's lay leaves the "
    "corner-visible crumple less covered (measured 0.74 -> 0.67 on seed 0); the paper-size demos "
    "gain (test_towel_paper_size_five_demos)",
)
def test_towel_teacher_straightens_small_towel(small_towel_run):
    r = small_towel_run
    assert r["after"]["coverage"] > r["before"]["coverage"]


def test_towel_cloud_matches_mesh(small_towel_run):
    from scipy.spatial import cKDTree

    r = small_towel_run
    bary = np.random.default_rng(0).dirichlet([1, 1, 1], size=50)
    dense = np.einsum("mk,tkd->tmd", bary, r["nodes0"][r["tris"]]).reshape(-1, 3)
    d, _ = cKDTree(dense).query(r["cloud"])
    assert r["cloud"].shape[0] > 200
    assert np.mean(d) < 0.005 and np.percentile(d, 95) < 0.01


def test_towel_seeds_differ_and_reproduce(small_towel_run):
    with TowelWorld(SMALL_TOWEL, seed=0) as w:
        assert np.array_equal(w.nodes(), small_towel_run["nodes0"])
    covs = []
    for s in (1, 2):
        with TowelWorld(SMALL_TOWEL, seed=s) as w:
            nd = w.nodes()
            assert np.abs(nd - small_towel_run["nodes0"]).max() > 0.01
            covs.append(w.metrics()["coverage"])
    assert all(c < 0.9 for c in covs)


@pytest.mark.slow
def test_towel_paper_size_five_demos(tmp_path):
    paths = deformable.synthesize("towel", {}, seed=0, n_demos=5, out_dir=tmp_path)
    ds = [load_demo(x, kind="towel") for x in paths]
    before = np.array([d.meta["metrics_before"]["coverage"] for d in ds])
    after = np.array([d.meta["metrics_after"]["coverage"] for d in ds])
    # from the corner-visible crumple (coverage ~0.72) every demo gains (seed 0: by 0.04-0.14, mean
    # 0.72 -> 0.79; docs/worlds.md, "Towel: how its choices were found")
    assert np.all(after > before) and np.mean(after) > np.mean(before) + 0.05
    assert len({round(b, 6) for b in before}) == 5  # seeded crumples differ


# ----------------------------------------------------------------------------------------------
# pipe
# ----------------------------------------------------------------------------------------------
from lfd.sim.pipe import PipeWorld, pipe_metrics, pipe_teacher_plan  # noqa: E402


def _wrap(radius, axis_z=0.2):
    th = np.linspace(-np.pi / 2, 1.5 * np.pi, 80)
    loop = np.c_[radius * np.cos(th), np.linspace(-0.01, 0.01, 80), axis_z + radius * np.sin(th)]
    bottom = axis_z - radius
    leg_in = np.c_[np.linspace(0.5, 0.01, 20), np.full(20, -0.01), np.full(20, bottom - 0.003)]
    leg_out = np.c_[np.linspace(-0.01, 0.5, 20), np.full(20, 0.01), np.full(20, bottom + 0.003)]
    return np.vstack([leg_in, loop, leg_out])


def test_pipe_metrics_handmade():
    axis = np.array([0.0, 0.2])
    loose = pipe_metrics(_wrap(0.06), axis, 0.02, 0.005)
    assert loose["wraps"] >= 1.0 and loose["on_pipe"] == 1
    assert loose["slack_m"] == pytest.approx(0.06 - 0.025, abs=0.005)
    assert loose["contact_fraction"] == 0.0
    tight = pipe_metrics(_wrap(0.025), axis, 0.02, 0.005)
    assert tight["on_pipe"] == 1 and tight["slack_m"] < 0.002 and tight["contact_fraction"] > 0.9
    off = np.c_[np.linspace(0.3, 1.0, 30), np.zeros(30), np.zeros(30)]
    m = pipe_metrics(off, axis, 0.02, 0.005)
    assert m["on_pipe"] == 0 and math.isinf(m["slack_m"])


def test_pipe_teacher_pulls_rope_taut():
    with PipeWorld({}, seed=0) as w:
        before = w.metrics()
        assert before["on_pipe"] == 1 and before["tension_N"] == 0.0
        execute_plan(w, pipe_teacher_plan(w, 0, {}))  # a faster pull jerks the 6.5 kg hands: the rope slips
        after = w.metrics()
    assert after["on_pipe"] == 1  # stays on
    assert after["tension_N"] > 3.0  # and is taut
    assert after["slack_m"] < 0.02


def test_chord_resample_keeps_segment_length_across_a_kink():
    from lfd.sim.rope import chord_resample

    # a 150 degree hairpin: arc-length resampling would put two nodes closer than a segment
    pts = np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0], [0.43, 0.25, 0.0]])
    nd = chord_resample(pts, 0.02)
    np.testing.assert_allclose(np.linalg.norm(np.diff(nd, axis=0), axis=1), 0.02, atol=1e-12)
    assert segment_polyline_distance(nd, pts).max() < 1e-9  # every node on the polyline
    assert len(nd) >= 48  # ~ (0.5 + 0.5) / 0.02, minus what the corner cuts


def test_pipe_worlds_of_the_default_demos_settle():
    """The five demo scenes of seed 0 build and settle with closed joints (demo 1 used to diverge)."""
    for k in range(5):
        with PipeWorld({"settle_s": 0.3}, seed=demo_seed(0, k)) as w:
            assert w.stretch_ratio() < 1.05
            assert w.metrics()["on_pipe"] == 1


# ----------------------------------------------------------------------------------------------
# Panda (7-DOF, torque control) sharing the controller interface
# ----------------------------------------------------------------------------------------------
from lfd.sim.pybullet_util import connect, disconnect, min_jerk  # noqa: E402
from lfd.sim.robot import PandaArms, PandaTaskSpace  # noqa: E402


def test_panda_joint_space_holds_pose_under_gravity():
    cid = connect(1e-3, 20)
    try:
        arm = PandaArms(cid, [[0, 0, 0]])
        q0, _ = arm.joint_state()
        target = q0 + 0.1
        for _ in range(1500):
            arm.step(target, np.zeros_like(q0), np.zeros_like(q0), 300.0, 10.0)
        arm.check()
        q, _ = arm.joint_state()
        assert np.abs(q - target).max() < 0.02
    finally:
        disconnect(cid)


def test_panda_task_space_tracks_and_senses_force():
    cid = connect(1e-3, 20)
    try:
        r = PandaTaskSpace(cid, [[0.5, -0.6, 0.0]], [np.pi / 2], [[0.5, 0.0, 0.1]])
        x0, _ = r.ee_pose()
        assert np.linalg.norm(x0[0] - [0.5, 0.0, 0.1]) < 0.005
        goal = x0 + np.array([[0.1, 0.1, 0.05]])
        t = np.arange(0, 1.5, 1e-3)
        traj = min_jerk(t, 0, 1.0, x0[0], goal[0])
        for i in range(t.size):
            r.step(traj[i][None], np.zeros((1, 3)), np.zeros((1, 3)), 1500.0, 80.0)
        r.check()
        x, _ = r.ee_pose()
        assert np.linalg.norm(x - goal) < 0.01
        F, _ = r.ee_wrench()
        assert np.linalg.norm(F) < 2.0
    finally:
        disconnect(cid)


@pytest.mark.slow
def test_rope_panda_mode_tightens():
    with RopeWorld({"mode": "panda"}, seed=0) as w:
        before = w.metrics()
        execute_plan(w, rope_teacher_plan(w, 0))
        after = w.metrics()
    assert after["loop_diameter_m"] < 0.5 * before["loop_diameter_m"]


@pytest.mark.parametrize("world", ["rope", "towel", "whiteboard"])
def test_unknown_robot_mode_is_refused_naming_the_modes(world):
    cls = {"rope": RopeWorld, "towel": TowelWorld, "whiteboard": WhiteboardWorld}[world]
    with pytest.raises(ValueError, match="'floating' or 'panda'"):
        cls({"mode": "pr2"}, seed=0)


def test_whiteboard_panda_holds_the_eraser_and_presses_with_the_commanded_force():
    import pybullet as p

    from lfd.sim.robot import PandaArms

    with WhiteboardWorld({"mode": "panda"}, seed=0) as w:
        plan = whiteboard_teacher_plan(w, 0)
        ch, _ = execute_plan(w, plan)
        after = w.metrics()
        tip = p.getLinkState(w.robot.ids[0], PandaArms.EE_LINK, physicsClientId=w.cid)[4]
        eraser = p.getBasePositionAndOrientation(w.eraser, physicsClientId=w.cid)[0]
    assert after["erased_fraction"] > 0.6
    # the fixed constraint keeps the eraser's centre at the fingertip centre
    assert np.linalg.norm(np.subtract(tip, eraser)) < 2e-3
    # while erasing, the board pushes back with about the teacher's pressing force (Newton's third
    # law; the eraser's weight is the arm's payload), and the torque-based estimate reads it
    press = plan.meta["press_force_N"]
    assert after["mean_normal_force_N"] == pytest.approx(press, rel=0.2)
    erasing = ch["stage"] == 1
    assert -np.median(ch["force_N"][erasing, 0, 2]) == pytest.approx(press, rel=0.1)


def test_towel_panda_pinch_follows_the_arm_and_releases():
    from lfd.sim.robot import PandaTaskSpace

    params = {**SMALL_TOWEL, "mode": "panda"}
    with TowelWorld({**SMALL_TOWEL}, seed=3, stage="fold") as w:
        floating_nodes = w.nodes()
    with TowelWorld(params, seed=3, stage="fold") as w:
        assert isinstance(w.robot, PandaTaskSpace)
        # the arms are mounted after the scene settled: the same towel as in the floating mode
        np.testing.assert_array_equal(w.nodes(), floating_nodes)
        c0 = w.corner_indices()[0]
        x0, _ = w.robot.ee_pose()
        corner = w.nodes()[c0] + [0.0, 0.0, 0.005]
        t = np.arange(0.0, 2.0 + 1e-9, 0.01)
        pos = np.repeat(x0[None], t.size, axis=0)
        pos[:, 0] = np.where(
            (t <= 1.0)[:, None],
            min_jerk(t, 0.0, 1.0, x0[0], corner),
            min_jerk(t, 1.1, 1.8, corner, corner + [0.0, 0.0, 0.15]),
        )
        grip = np.zeros((t.size, 2), int)
        grip[t >= 1.0, 0] = 1
        Kp = np.broadcast_to(1500.0 * np.eye(3), (t.size, 2, 3, 3)).copy()
        Kv = 2.0 * np.sqrt(Kp * w.robot.mass) * 1.5
        plan = ControllerPlan(
            t, pos, np.gradient(pos, t, axis=0), np.zeros((t.size, 2, 3)), Kp, Kv, grip, np.zeros(t.size, int)
        )
        execute_plan(w, plan)
        lifted = w.nodes()[c0]
        tip, _ = w.robot.ee_pose()
        assert lifted[2] > corner[2] + 0.12  # the pinched corner went up with the arm
        assert np.linalg.norm(lifted - tip[0]) < 0.03
        w.release(0)
        w.settle(0.4)
        assert w.nodes()[c0][2] < 0.03  # released: the corner fell back


def test_towel_fold_error_handmade():
    from lfd.sim.towel import fold_error

    V, F, nx, ny = grid_mesh(0.68, 0.42, 0.03)
    folded = V.copy()
    folded[folded[:, 1] < 0, 1] *= -1  # near half folded onto the far half
    assert fold_error(folded, nx, ny) == pytest.approx(0.0, abs=1e-12)
    # flat: mirrored rows are 2|y| apart; mean over the near half rows
    rows = np.linspace(-0.21, 0.21, ny)[: ny // 2]
    assert fold_error(V, nx, ny) == pytest.approx(np.mean(2 * np.abs(rows)), rel=1e-9)


@functools.lru_cache(maxsize=None)
def _towel_panda_teacher(stage: str) -> tuple[dict, dict]:
    """Metrics before and after the towel teacher's plan on the Pandas, seed 1 (one run per stage)."""
    with TowelWorld({"mode": "panda"}, seed=1, stage=stage) as w:
        before = w.metrics()
        execute_plan(w, towel_teacher_plan(w, 1))
        return before, w.metrics()


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["straighten", "fold"])
def test_towel_panda_teacher_does_both_stages(stage):
    before, after = _towel_panda_teacher(stage)
    if stage == "straighten":
        # the stage's force-driven part: the held corners end at least the towel's width apart
        # (measured 1.06 W, the pull's stretch of the cloth), and the lay lowers the heap
        assert after["straightened"] > 0.95
        assert after["height_max_m"] < before["height_max_m"]
        assert not after["slipped"] and not after["missed_grasp"]
    else:
        assert after["fold_error_m"] < 0.5 * before["fold_error_m"]


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="the ceiling of docs/studies.md (Towels): on this scene the straightened "
    "towel's lay drags it and lowers the coverage (measured 0.727 -> 0.611), as it does on some "
    "test scenes of the studies' teacher-on-the-test-scene rows",
)
def test_towel_panda_teacher_raises_the_coverage_on_seed_1():
    before, after = _towel_panda_teacher("straighten")
    assert after["coverage"] > before["coverage"]


@pytest.mark.slow
def test_towel_fold_stage(tmp_path):
    paths = deformable.synthesize("towel", SMALL_TOWEL, seed=0, n_demos=1, out_dir=tmp_path, stage="fold")
    d = load_demo(paths[0])
    assert d.meta["stage"] == "fold"
    assert d.meta["metrics_after"]["fold_error_m"] < 0.5 * d.meta["metrics_before"]["fold_error_m"]
    assert d.meta["metrics_after"]["coverage"] < 0.7
