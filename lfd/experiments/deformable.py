"""Warp-plus-gain executions on the deformable-object tasks (paper 001, Fig. 3, Sec. VII).

One *cell* of a study is a test scene (a task at a size, a scene seed) and a
method. The pipeline per test scene is:

1. render the test scene's initial point cloud (:func:`lfd.sim.deformable.scene_cloud`);
2. register every demonstration's initial cloud to it with TPS-RPM, warp the
   demonstrated end-effector positions and forces, order the demos by
   registration cost and DTW-align them to the closest one
   (:func:`lfd.warped_demos.warp_and_align`) -- :func:`warp_to_scene`;
3. build the controller plan of the method (:func:`controller_plan`):

   ``ours``                 mean trajectory, mean force ``ū_t`` and the
                            time-varying gains of the inverse-Wishart model
                            (:func:`lfd.impedance.fit_variable_impedance`;
                            wp = 0.1, wv = 10, σ = 1 s, and the prior gains
                            K0p, K0v on the robot's default scale, see below);
   ``force_default_gains``  the same mean trajectory and ``ū_t`` with the
                            robot's fixed default PD gains;
   ``kinematic``            the mean trajectory with the default PD gains and
                            no force term (the paper's prior, kinematics-only
                            trajectory transfer);
   ``gmr``                  beyond the paper, another group's method: the GMR
                            mean path and force of a Gaussian mixture over
                            (t, pose, force) of the same demos, stiffness from
                            their variability (:func:`fit_gmr_plan`,
                            :mod:`lfd.gmr_impedance`);

4. execute it in the rebuilt test scene (:func:`lfd.sim.deformable.run_episode`)
   and read the task metrics from the final simulator state.

Gripper commands (``grip``) and stage labels come from the reference (closest)
demonstration, whose time axis the aligned demos share.

Robot default gains and the prior
---------------------------------
The robot (:mod:`lfd.sim.robot`: hands with the Panda's 6.5 kg Cartesian
inertia) has one default Cartesian stiffness per task, ``task.params.
default_Kp_N_m`` = 1500 N/m, and damping ``default_Kv_N_s_m`` = 197.5 N s/m
(critical for 6.5 kg): the teachers' position-driven spring, the baselines'
fixed gains, and -- paper 001, Sec. VI-B: K0p and K0v are chosen "on the same
order as the default PD gains" of the robot -- the prior gains of ``ours``
(``conf/method/ours.yaml`` interpolates them from the task). The paper's
literal numbers for its PR2, K0p = 100 N/m and K0v = 20 N s/m, are the
option ``method=ours_paper_prior``.

``execution`` (``LearnerSettings.execution``):

``"learned"``  the learned gains are executed as they are (the paper's text);
``"pfactor"``  the authors' public execution code (``lfd/environment/
               robot_world.py`` of the Berkeley lfd repository) adds the
               robot's default PD gains scaled by
               ``pfactor = clip(min_xyz |Kp_learned| / 100, 0, 1)`` per arm and
               time step (:func:`lfd.control.pfactor`; the code stores the
               gains negative, so its ``max(diag(Kp)) / -100`` is the smallest
               magnitude): the arm gets the full default stiffness only where
               the learned gain reaches 100 N/m along every axis
               (``method=ours_pfactor``, with the paper's literal prior).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..data import Demo
from ..impedance import ImpedancePlan, fit_variable_impedance
from ..settings import LearnerSettings
from ..tasks import registry
from ..warped_demos import WarpedDemos, warp_and_align

log = logging.getLogger(__name__)

__all__ = [
    "METHODS",
    "LearnerSettings",
    "WarpResult",
    "warp_to_scene",
    "fit_plan",
    "controller_plan",
    "PRIMARY_METRICS",
    "teacher_test_plan",
]

#: Methods of the deformable studies, in table order.
METHODS = ("ours", "force_default_gains", "kinematic")
#: Variable-impedance baselines of other groups, beyond the paper (``gmr``: :mod:`lfd.gmr_impedance`).
BASELINES = ("gmr",)
#: Labels used in tables.
METHOD_LABELS = {
    "ours": "ours (learned gains + force)",
    "force_default_gains": "default gains + force",
    "kinematic": "kinematic only",
    "ours_paper_prior": "ours, paper's prior (K0p=100 N/m, K0v=20 N s/m)",
    "ours_pfactor": "ours, paper's prior + pfactor x default PD (authors' execution)",
    "ours_fullcov": "ours, full 3x3 covariances per arm",
    "gmr": "GMR: stiffness from demo variability (Calinon et al. 2010)",
    "teacher": "teacher on the test scene (privileged; the ceiling)",
}

#: Headline metric(s) per task and stage, from each task's spec (:mod:`lfd.tasks`), the first the one the
#: study's figure plots: (stage, metric key,
#: table label, unit scale, unit,
#: True = lower is better / False = higher is better / None = context, no direction).
PRIMARY_METRICS: dict[str, list[tuple[str, str, str, float, str, bool | None]]] = {
    name: [m.as_tuple() for m in spec.metrics] for name, spec in registry().items()
}


@dataclass
class WarpResult:
    """Demonstrations warped into one test scene and aligned (see :func:`warp_to_scene`).

    Attributes
    ----------
    warped : WarpedDemos
        Aligned warped positions ``q`` (D, T, 3 n_arms) m and forces ``u`` N.
    grip : ndarray, shape (T, n_arms), int
        Gripper commands of the reference demo.
    stage : ndarray, shape (T,), int
        Stage labels of the reference demo.
    test_cloud : ndarray, shape (P, 3)
        The test scene's (full-resolution) cloud.
    demo_clouds : list of ndarray
        The demos' initial clouds, input order.
    demo_pos : list of ndarray
        The demos' raw end-effector positions (T_d, n_arms, 3), input order.
    n_arms : int
    """

    warped: WarpedDemos
    grip: np.ndarray
    stage: np.ndarray
    test_cloud: np.ndarray
    demo_clouds: list
    demo_pos: list
    n_arms: int

    def to_arrays(self) -> dict[str, np.ndarray]:
        w = self.warped
        out = {
            "t_s": w.t,
            "q_m": w.q,
            "u_N": w.u,
            "order": w.order,
            "costs": w.costs,
            "grip": self.grip,
            "stage": self.stage,
            "test_cloud_m": self.test_cloud,
        }
        for k, (c, p) in enumerate(zip(self.demo_clouds, self.demo_pos)):
            out[f"demo_cloud_{k}"] = c
            out[f"demo_pos_{k}"] = p
            out[f"warped_demo_cloud_{k}"] = w.warps[k].forward(c) if w.warps else c
        return out

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> "WarpResult":
        D = a["q_m"].shape[0]
        t = a["t_s"]
        wd = WarpedDemos(
            t=t,
            q=a["q_m"],
            qd=np.gradient(a["q_m"], t, axis=1),
            u=a["u_N"],
            order=a["order"],
            costs=a["costs"],
            warps=[],
        )
        n_arms = a["q_m"].shape[2] // 3
        return cls(
            wd,
            a["grip"].astype(int),
            a["stage"].astype(int),
            a["test_cloud_m"],
            [a[f"demo_cloud_{k}"] for k in range(D) if f"demo_cloud_{k}" in a],
            [a[f"demo_pos_{k}"] for k in range(D) if f"demo_pos_{k}" in a],
            n_arms,
        )


def _downsample(cloud: np.ndarray, voxel_m: float | None) -> np.ndarray:
    if not voxel_m:
        return cloud
    from ..registration.pointcloud import voxel_downsample

    return voxel_downsample(cloud, voxel_m)


def warp_to_scene(
    demos: list[Demo],
    test_cloud: np.ndarray,
    *,
    registration: dict | None = None,
    voxel_m: float | None = None,
    window: int | None = None,
) -> WarpResult:
    """Register, warp and align ``demos`` into the scene of ``test_cloud`` (Fig. 3, left half).

    Parameters
    ----------
    demos : list of Demo
        Demonstrations of one stage (``t_s``, ``pos_m`` (T, n_arms, 3),
        ``force_N``, ``cloud_m``, ``grip``, ``stage``).
    test_cloud : ndarray, shape (P, 3)
        Test scene cloud, m.
    registration : dict, optional
        Keyword arguments of :func:`lfd.registration.tps_rpm`.
    voxel_m : float, optional
        Voxel size the clouds are downsampled to before registration (m);
        the towel's dense cloud needs it, a rope's does not.
    window : int, optional
        Sakoe-Chiba band of the DTW (samples).

    Returns
    -------
    WarpResult
    """
    if len(demos) < 2:
        raise ValueError(f"need at least 2 demonstrations to learn gains, got {len(demos)}")
    arms = {d["pos_m"].shape[1] for d in demos}
    if len(arms) != 1:
        raise ValueError(f"demonstrations have different numbers of arms: {sorted(arms)}")
    n_arms = arms.pop()
    test_cloud = np.asarray(test_cloud, float)
    small = [
        {"t_s": d["t_s"], "pos_m": d["pos_m"], "force_N": d["force_N"], "cloud_m": _downsample(d["cloud_m"], voxel_m)}
        for d in demos
    ]
    wd = warp_and_align(small, _downsample(test_cloud, voxel_m), window=window, registration=registration)
    ref = demos[int(wd.order[0])]
    T = wd.t.shape[0]
    grip = ref["grip"] if "grip" in ref else np.ones((T, n_arms), int)
    stage = ref["stage"]
    if grip.shape[0] != T or stage.shape[0] != T:
        raise ValueError(
            f"reference demo has {grip.shape[0]} grip / {stage.shape[0]} stage samples, the aligned demos {T}"
        )
    return WarpResult(
        wd,
        np.asarray(grip, int),
        np.asarray(stage, int),
        test_cloud,
        [np.asarray(d["cloud_m"], float) for d in demos],
        [np.asarray(d["pos_m"], float) for d in demos],
        n_arms,
    )


def fit_plan(warp: WarpResult, settings: LearnerSettings) -> ImpedancePlan:
    """Mean trajectory, mean force and time-varying gains (Sec. VI) of the warped demos.

    ``settings.covariance == "full"`` fits each arm on its own with full 3x3
    covariances (:func:`lfd.impedance.fit_gains` with ``per_dof=False``) and
    assembles block-diagonal gains (T, 3n, 3n); the returned plan's ``cov``
    then holds the per-arm MAP covariances, shape (T, n_arms, 9, 9).
    """
    kw: dict[str, Any] = dict(sigma=settings.sigma, K0p=settings.K0p, K0v=settings.K0v, wp=settings.wp, wv=settings.wv)
    if settings.nu is not None:
        kw["nu"] = settings.nu
    data = warp.warped.as_mapping()
    if settings.covariance == "diagonal":
        return fit_variable_impedance(data, **kw)
    n = warp.n_arms
    arms = [
        fit_variable_impedance(
            {"q": data["q"][..., 3 * a : 3 * a + 3], "u": data["u"][..., 3 * a : 3 * a + 3], "t": data["t"]},
            per_dof=False,
            **kw,
        )
        for a in range(n)
    ]
    T = arms[0].n_steps

    def blocks(name):
        out = np.zeros((T, 3 * n, 3 * n))
        for a, arm in enumerate(arms):
            out[:, 3 * a : 3 * a + 3, 3 * a : 3 * a + 3] = getattr(arm, name)
        return out

    def cat(name):
        return np.concatenate([getattr(arm, name) for arm in arms], axis=1)

    a0 = arms[0]
    return ImpedancePlan(
        t=a0.t,
        q_mean=cat("q_mean"),
        qd_mean=cat("qd_mean"),
        u_mean=cat("u_mean"),
        Kp=blocks("Kp"),
        Kv=blocks("Kv"),
        Kp_raw=blocks("Kp_raw"),
        Kv_raw=blocks("Kv_raw"),
        cov=np.stack([arm.cov for arm in arms], axis=1),
        sigma=a0.sigma,
        K0p=a0.K0p,
        K0v=a0.K0v,
        wp=a0.wp,
        wv=a0.wv,
        nu=a0.nu,
        per_dof=False,
        joint=a0.joint,
        constraint=a0.constraint,
        n_demos=a0.n_demos,
    )


def teacher_test_plan(task: str, params: dict, seed: int, stage: str | None = None):
    """The scripted teacher's own plan on a test scene: the ceiling row of a study.

    The teacher reads the privileged state of the test scene (the rope's ends, the towel's corners,
    the ink) as it does in its demonstrations; no warp, no learning. Its plan, executed on the same
    scene by :func:`lfd.sim.deformable.run_episode`, shows what the scene allows a demonstrator who
    sees it; a learned method's result is read against it.

    Parameters
    ----------
    task : str
    params : dict
        The test scene's ``task.params``.
    seed : int
        The test scene's seed (:func:`scene_seed`); also seeds the teacher's person-to-person variation.
    stage : str, optional

    Returns
    -------
    ControllerPlan
    """
    from ..sim.deformable import make_world, teacher_plan

    with make_world(task, params, seed, stage) as world:
        return teacher_plan(task, world, seed, params, stage)


def fit_gmr_plan(warp: WarpResult, settings: LearnerSettings) -> ImpedancePlan:
    """The ``gmr`` baseline's plan of the same warped, aligned demos (:mod:`lfd.gmr_impedance`).

    A Gaussian mixture over (t, pose, force) per arm, the number of components chosen on these
    demos (``settings.gmr_selection`` among 1, 2, 3, 4, 6, 8, ... ``gmr_max_components``); GMR mean
    path and force; stiffness from the inverse positional covariance mapped into
    [``gmr_K_min_N_m``, ``default_Kp_N_m``], damping critical for ``gmr_mass_kg``.
    """
    from ..gmr_impedance import fit_gmr_impedance

    return fit_gmr_impedance(
        warp.warped.as_mapping(),
        max_components=settings.gmr_max_components,
        selection=settings.gmr_selection,
        K_min=settings.gmr_K_min_N_m,
        K_max=settings.default_Kp_N_m,
        mass=settings.gmr_mass_kg,
        min_std=settings.gmr_min_std_m,
        arm_dims=3,
        fit_steps=settings.gmr_fit_steps,
        random_state=settings.gmr_seed,
    )


def _arm_blocks(K: np.ndarray, n_arms: int) -> np.ndarray:
    """(T, 3n, 3n) -> (T, n, 3, 3): the per-arm diagonal blocks (no cross-arm coupling)."""
    T = K.shape[0]
    out = np.empty((T, n_arms, 3, 3))
    for a in range(n_arms):
        out[:, a] = K[:, 3 * a : 3 * a + 3, 3 * a : 3 * a + 3]
    return out


def controller_plan(warp: WarpResult, method: str, settings: LearnerSettings, impedance: ImpedancePlan | None = None):
    """The :class:`~lfd.sim.world.ControllerPlan` of ``method`` for one warped scene.

    Parameters
    ----------
    warp : WarpResult
    method : {"ours", "force_default_gains", "kinematic", "gmr"}
    settings : LearnerSettings
    impedance : ImpedancePlan, optional
        A plan already fitted by :func:`fit_plan` (by :func:`fit_gmr_plan` for ``gmr``; fitted
        here if omitted).

    Returns
    -------
    plan : ControllerPlan
    impedance : ImpedancePlan
        The fitted model (its mean trajectory is shared by all methods).
    """
    from lfd.control.plan import ControllerPlan

    if method not in METHODS + BASELINES:
        raise ValueError(f"unknown deformable method {method!r}; known: {list(METHODS + BASELINES)}")
    fit = fit_gmr_plan if method == "gmr" else fit_plan
    imp = impedance if impedance is not None else fit(warp, settings)
    n = warp.n_arms
    T = imp.n_steps
    t = imp.t - imp.t[0]
    pos = imp.q_mean.reshape(T, n, 3)
    vel = imp.qd_mean.reshape(T, n, 3)
    eye = np.eye(3)
    if method in ("ours", "gmr"):  # the learned gains and the mean force of the model
        force = imp.u_mean.reshape(T, n, 3)
        Kp, Kv = _arm_blocks(imp.Kp, n), _arm_blocks(imp.Kv, n)
        if settings.execution == "pfactor":
            # learned gains + the default PD scaled by clip(min_xyz |Kp| / 100, 0, 1) (authors' code)
            from ..control import pfactor

            pf = pfactor(Kp, settings.pfactor_ref_N_m)
            Kp = Kp + pf[..., None, None] * settings.default_Kp_N_m * eye
            Kv = Kv + pf[..., None, None] * settings.default_Kv_N_s_m * eye
    else:
        force = imp.u_mean.reshape(T, n, 3) if method == "force_default_gains" else np.zeros((T, n, 3))
        Kp = np.broadcast_to(settings.default_Kp_N_m * eye, (T, n, 3, 3)).copy()
        Kv = np.broadcast_to(settings.default_Kv_N_s_m * eye, (T, n, 3, 3)).copy()
    plan = ControllerPlan(
        t, pos, vel, force, Kp, Kv, warp.grip, warp.stage, meta={"method": method, **settings.to_dict()}
    )
    return plan, imp
