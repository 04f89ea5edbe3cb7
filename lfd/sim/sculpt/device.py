r"""The sculpting world: a 2-DOF admittance-controlled device engraving plasticine.

This is the simulator of paper 000 (Koropouli, Hirche, Lee), Sec. IV-A: a
2-DOF linear-actuated haptic device (ThrustTube) carrying a plastic sculpting
tool, admittance-controlled with mass :math:`M = 40` kg, damping
:math:`D = 30` N s/m and stiffness :math:`K = 10` N/m at 1 kHz, engraving a
homogeneous plasticine block.

The device model
----------------
Under admittance control the device *is* the virtual dynamics: its inner
position loop makes the end-effector follow the solution of

.. math::  M \ddot x + D \dot x + K x = f_\mathrm{applied} + f_\mathrm{env}

per direction (normal :math:`n` and parallel :math:`p`), so it is integrated
directly (exact with respect to the paper's equation, deterministic; no
carriage masses or inner-loop bandwidth to invent, as a PyBullet prismatic
model would need). Integration is semi-implicit (symplectic) Euler at
``dt = 1 ms``; with :math:`M = 40` kg every stiffness/damping ratio satisfies
:math:`c\,dt/M \ll 1` (largest effective damping below ~2000 N s/m gives
0.05), so the scheme is stable and accurate. Why not PyBullet (a profile of a
PyBullet version): ``docs/worlds.md``, *Sculpting: how its choices were found*.

Coordinates
-----------
``x = [x_n, x_p]`` in metres. ``x_n`` is the depth of the tool tip below the
plasticine surface (positive into the material; the tool starts touching the
surface, ``x_n = 0``), ``x_p`` the position along the engraving direction.
Forces are positive along positive ``x``.

The plasticine model
--------------------
Plasticine is a visco-plastic (Bingham-like) solid: it does not spring back
(no elastic term anywhere below), it yields above a stress, and above yield
its resistance grows with the shear rate. With penetration depth
:math:`d = \max(x_n, 0)`, a smooth sign :math:`s(v) = \tanh(v / v_0)`
(regularised Coulomb/yield switch) and :math:`s^+(v) = \max(s(v), 0)`:

Normal direction (pressing the tool in)::

    f_env,n = -[ p_y A_tip s+(xd_n)                  # tip indentation (yield) pressure, only when advancing
                 + 2 tau_w w d s(xd_n)               # yield shear on the two blade faces in contact
                 + (mu_p A_tip / delta
                    + mu_p 2 w d / delta) xd_n ]     # viscous (Bingham plastic viscosity) shear

so the normal resistance grows with depth (wall terms ~ d) and with normal
speed (viscous term, and the yield switch). Retracting (``xd_n < 0``) meets
only the wall terms: the material above the tip is already displaced.

Parallel direction (engraving): the blade shears off a chip of cross-section
``w d``: the *mass the tool pushes* per unit travel is ``rho w d``, so the
cutting resistance scales with depth times contact width (orthogonal cutting
with a 45-degree shear plane needs about ``2 tau_y`` per unit chip area)::

    f_env,p = -[ (2 tau_y w d + mu_c |f_yield,n|) s(xd_p)   # cutting + friction of the normal load on the blade
                 + (mu_p w d / delta) xd_p ]                   # viscous shear of the chip
              - rho w d l_c xdd_p                              # inertia of the chip carried ahead (tiny)

``f_yield,n`` is the non-viscous part of the normal reaction, so the
parallel resistance is coupled to both normal states ``x_n`` (through ``d``)
and ``xd_n`` (through the normal load), as the paper's coupling
``c_p = [x_n, xd_n]`` assumes; there is no coupling from parallel to normal
(``c_n = 0``). Outside the material (``d = 0``, ``x_n < 0``) the tool is in
air and ``f_env = 0``.

Constants (``MediumParams``), chosen from the physics of modelling clay, not
fitted to the paper's tables:

=============  ========  =========  =======================================================
name           value     unit       source / reasoning
=============  ========  =========  =======================================================
``w``          0.010     m          blade width of a small wire/spatula sculpting tool
``e``          0.002     m          blade-edge thickness, ``A_tip = w e = 2e-5 m^2``
``p_y``        1.0e5     Pa         indentation pressure of plasticine (~3x its yield stress, Tabor)
``tau_y``      1.5e4     Pa         shear yield stress of modelling clay (reported 10-50 kPa)
``tau_w``      2.0e3     Pa         adhesive shear at the blade faces (smooth plastic on clay)
``mu_p``       1.0e3     Pa s       Bingham plastic viscosity of plasticine above yield
``delta``      1.0e-3    m          thickness of the sheared boundary layer at the blade
``mu_c``       0.3       -          plastic-on-clay friction coefficient
``rho``        1.8e3     kg/m^3     density of plasticine
``l_c``        0.01      m          length of the chip carried ahead of the blade
``v_0``        1.0e-3    m/s        regularisation speed of the yield switch
=============  ========  =========  =======================================================

At 15 mm depth and 5 mm/s insertion the normal resistance is ~4 N, and
engraving at 10 mm/s needs ~6 N: forces a person applies to plasticine.

Other media (Hydra group ``sim/medium``)
----------------------------------------
The clay above (``sim/medium=clay``, :class:`MediumParams`) is the default. Two
more media change one physical assumption each, so that a study can tell which
of the paper's claims depend on the material (the paper gives no force scale
and no material model, so no medium is "the paper's"). Neither was fitted to
the paper's tables.

``sim/medium=viscoelastic`` (:class:`ViscoelasticParams`): a smooth
Kelvin-Voigt solid, e.g. a soft silicone gel. The clay's yield switch and its
Coulomb (friction, yield-stress) terms are replaced by a linear spring; the
viscous terms are the clay's (same ``mu``, ``delta``), so only the
non-smooth part changes::

    f_env,n = -[ k_e d + mu (A_tip + 2 w d) / delta * xd_n ]
    f_env,p = -[ mu w d / delta * xd_p ]
    k_e     = (2 / sqrt(pi)) E / (1 - nu^2) sqrt(A_tip)

``k_e`` is the contact stiffness of a rigid flat punch of area ``A_tip`` on an
elastic half-space (Pharr, Oliver & Brotzen 1992: ``S = 2/sqrt(pi) E* sqrt(A)``);
the blade's flanks move parallel to their faces and carry only shear. The
small-strain formula is used beyond its range (depths of 10-20 mm against a
4.5 mm punch): a model choice that keeps the medium exactly linear in the
state at a fixed depth, which is the property this medium exists to test.
Along the engraving direction the material flows around the blade (no
steady elastic load, no yield): viscous drag only. ``E = 30 kPa``, ``nu =
0.5``: soft, incompressible silicone gels (Ecoflex 00-10 to 00-30 have
tensile moduli of ~30-70 kPa); ``k_e = 202 N/m``, so 16 mm of depth holds
3.2 N, the clay's force scale.

``sim/medium=coupled_clay`` (:class:`CoupledClayParams`): the clay plus the
thrust of orthogonal cutting. The chip sliding up the rake face pushes the tool
away from the work (Merchant 1945): with friction angle ``beta = atan(mu_c)``
and rake angle ``alpha``, the thrust is ``F_t = tan(beta - alpha) |F_c|``,
where ``F_c = 2 tau_y w d s(xd_p) + mu_p w d / delta xd_p`` is the cutting force
(shear plane and chip viscosity, without the blade friction of the normal load,
which would make the law implicit)::

    f_env,n = f_env,n(clay) - tan(atan(mu_c) - alpha) |F_c|     # pushes the tool up (out of the clay)
    f_env,p = f_env,p(clay)

so the normal resistance depends on the parallel motion (``c_n`` would need
``xd_p`` and ``x_n``), which the clay and the paper's policy inputs
``s_n = [x_n, xd_n, xdd_n]`` leave out. ``alpha = 0``: a blade held
perpendicular to the surface, as the device holds the tool; with ``mu_c = 0.3``
the thrust is 0.3 ``|F_c|`` (1.4 N while engraving 15 mm deep).

Divergence detection: if a state becomes non-finite, leaves ``|x| < x_max``
or exceeds ``|xd| < v_max``, :class:`SimulationDiverged` is raised naming the
parameters to change.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import SimulationDiverged

# the device's and media's parameters (plain dataclasses; lfd.config builds schemas from them)
from .params import MEDIA, ClayParams, CoupledClayParams, DeviceParams, MediumParams, ViscoelasticParams

__all__ = [
    "DeviceParams",
    "MediumParams",
    "ClayParams",
    "ViscoelasticParams",
    "CoupledClayParams",
    "MEDIA",
    "SculptWorld",
    "Trajectory",
    "SimulationDiverged",
]


@dataclass
class Trajectory:
    """A simulated run sampled at the device rate.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times in s.
    x, xd, xdd : ndarray, shape (N, 2)
        True position (m), velocity (m/s) and acceleration (m/s^2), ``[n, p]``.
    f_applied : ndarray, shape (N, 2)
        Force applied to the device (user or policy), N.
    f_env : ndarray, shape (N, 2)
        Medium reaction, N.
    info : dict
        Extra per-run arrays (e.g. the demonstrator's desired trajectory).
    """

    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    f_applied: np.ndarray
    f_env: np.ndarray
    info: dict = field(default_factory=dict)


class SculptWorld:
    """Admittance device + plasticine medium, integrated at ``device.dt_s``.

    Parameters
    ----------
    device : DeviceParams
    medium : MediumParams, ViscoelasticParams or CoupledClayParams
        The material (default: the clay).
    """

    def __init__(self, device: DeviceParams | None = None, medium=None):
        self.device = device or DeviceParams()
        self.medium = medium or MediumParams()
        if not callable(getattr(self.medium, "reaction", None)):
            raise TypeError(
                f"medium must be one of {sorted(MEDIA)} (a class with reaction()), got {type(self.medium).__name__}"
            )

    # ------------------------------------------------------------------ medium
    def env_force(self, x_n: float, xd_n: float, xd_p: float, xdd_p: float = 0.0) -> tuple[float, float]:
        """Medium reaction ``(f_env,n, f_env,p)`` in N for the given tool state."""
        return self.medium.reaction(x_n, xd_n, xd_p, xdd_p)

    # ------------------------------------------------------------- integrator
    def simulate(
        self,
        controller: Callable[[int, float, tuple, tuple], tuple[float, float]],
        n_steps: int,
        x0: tuple[float, float] = (0.0, 0.0),
        v0: tuple[float, float] = (0.0, 0.0),
        label: str = "simulation",
    ) -> Trajectory:
        """Integrate the device for ``n_steps`` steps.

        Parameters
        ----------
        controller : callable
            ``controller(k, t, x, xd) -> (f_n, f_p)``, the force applied at
            step ``k`` (N), given the current true state (tuples of floats).
        n_steps : int
            Number of samples (the trajectory has ``n_steps`` rows, the first
            being the initial state).
        x0, v0 : pair of float
            Initial position (m) and velocity (m/s).
        label : str
            Named in the divergence message.

        Raises
        ------
        SimulationDiverged
            Non-finite or runaway state.
        """
        if n_steps < 2:
            raise ValueError(f"n_steps must be >= 2, got {n_steps}")
        dev = self.device
        M, D, K, dt = dev.mass_kg, dev.damping_Ns_m, dev.stiffness_N_m, dev.dt_s
        X = np.empty((n_steps, 2))
        V = np.empty((n_steps, 2))
        A = np.empty((n_steps, 2))
        F = np.empty((n_steps, 2))
        E = np.empty((n_steps, 2))
        xn, xp = float(x0[0]), float(x0[1])
        vn, vp = float(v0[0]), float(v0[1])
        ap_prev = 0.0
        reaction = self.medium.reaction
        for k in range(n_steps):
            t = k * dt
            fn, fp = controller(k, t, (xn, xp), (vn, vp))
            en, ep = reaction(xn, vn, vp, ap_prev)
            an = (fn + en - D * vn - K * xn) / M
            ap = (fp + ep - D * vp - K * xp) / M
            X[k] = xn, xp
            V[k] = vn, vp
            A[k] = an, ap
            F[k] = fn, fp
            E[k] = en, ep
            # semi-implicit Euler
            vn += an * dt
            vp += ap * dt
            xn += vn * dt
            xp += vp * dt
            ap_prev = ap
            if not (
                abs(xn) < dev.x_max_m and abs(xp) < dev.x_max_m and abs(vn) < dev.v_max_m_s and abs(vp) < dev.v_max_m_s
            ):
                raise SimulationDiverged(
                    f"{label} diverged at t = {t:.3f} s (step {k}): x = ({xn:.3g}, {xp:.3g}) m, "
                    f"xd = ({vn:.3g}, {vp:.3g}) m/s, applied force = ({fn:.3g}, {fp:.3g}) N; limits "
                    f"|x| < sim.device.x_max_m = {dev.x_max_m} m, |xd| < sim.device.v_max_m_s = {dev.v_max_m_s} m/s. "
                    f"Check the applied forces (policy output or demonstrator gains), or the device "
                    f"parameters sim.device.mass_kg = {M}, sim.device.damping_Ns_m = {D}, sim.device.dt_s = {dt}."
                )
        t = np.arange(n_steps) * dt
        return Trajectory(t=t, x=X, xd=V, xdd=A, f_applied=F, f_env=E)

    def execute(
        self, t: np.ndarray, f_applied: np.ndarray, x0=(0.0, 0.0), v0=(0.0, 0.0), label="execution"
    ) -> Trajectory:
        """Apply a force profile open loop and record the realised motion.

        Parameters
        ----------
        t : ndarray, shape (N,)
            Times (s) at which ``f_applied`` is given; the profile is linearly
            interpolated onto the device clock and held after its end.
        f_applied : ndarray, shape (N, 2)
            Forces ``[f_n, f_p]`` in N (e.g. a policy's prediction ``f' = pi'(s')``).

        Returns
        -------
        Trajectory
            Sampled at the device rate over ``[t[0], t[-1]]``.
        """
        t = np.asarray(t, dtype=float)
        f_applied = np.asarray(f_applied, dtype=float)
        if t.ndim != 1 or f_applied.shape != (t.shape[0], 2):
            raise ValueError(f"t must be (N,) and f_applied (N, 2); got {t.shape} and {f_applied.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f_applied))):
            raise ValueError("t and f_applied must be finite (a policy returned NaN/inf forces?)")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        dt = self.device.dt_s
        n = int(round((t[-1] - t[0]) / dt)) + 1
        tt = t[0] + np.arange(n) * dt
        fn = np.interp(tt, t, f_applied[:, 0])
        fp = np.interp(tt, t, f_applied[:, 1])
        traj = self.simulate(lambda k, _t, _x, _v: (fn[k], fp[k]), n, x0=x0, v0=v0, label=label)
        traj.t = tt
        return traj
