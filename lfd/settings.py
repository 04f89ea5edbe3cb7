"""Settings of the deformable-object methods (paper 001): a plain dataclass, no heavy imports.

:class:`LearnerSettings` is what ``conf/method/{ours,force_default_gains,kinematic}.yaml``'s
``params`` become; :mod:`lfd.config` validates them with it when a config is composed, so it
lives here rather than in :mod:`lfd.experiments.deformable` (which re-exports it), away from
the registration and simulator code.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from .sim.params import DEFAULT_KP_N_M, DEFAULT_KV_N_S_M

__all__ = ["LearnerSettings"]


@dataclass
class LearnerSettings:
    """Settings of the method and its baselines (defaults: the paper's, Sec. VII).

    Parameters
    ----------
    sigma : float
        Temporal window of the covariance estimate, s.
    K0p, K0v : float
        Prior position (N/m) and velocity (N s/m) gains.
    wp, wv : float
        Prior weights.
    nu : float or None
        Inverse-Wishart degrees of freedom (``None``: the library default).
    default_Kp_N_m : float
        The robot's default position gain (baselines, ``pfactor``), N/m.
    default_Kv_N_s_m : float
        The robot's default velocity gain, N s/m.
    execution : {"learned", "pfactor"}
        How ``ours`` executes its gains (see :mod:`lfd.experiments.deformable`).
    pfactor_ref_N_m : float
        The learned stiffness that means the full default gains under
        ``execution="pfactor"`` (the authors' 100 N/m).
    covariance : {"diagonal", "full"}
        ``"diagonal"`` (the paper, Sec. VI-C): every degree of freedom in
        isolation, diagonal gains. ``"full"`` (the paper's stated future work):
        full 3x3 covariances of each arm's positions, velocities and forces,
        so ``Kp``, ``Kv`` are full symmetric PSD 3x3 matrices per arm
        (negative eigenvalues clipped); arms stay uncoupled.
    gmr_max_components, gmr_selection, gmr_K_min_N_m, gmr_mass_kg, gmr_min_std_m, gmr_fit_steps, gmr_seed
        ``method=gmr`` (:class:`lfd.gmr_impedance.GMRImpedance`): largest number of mixture
        components, how it is chosen (``"lodo"`` or ``"bic"``), the stiffness floor (N/m; the
        top is ``default_Kp_N_m``), the Cartesian mass of the critical damping (kg), the
        positional spread floor (m), time steps per demo given to EM, and the EM seed.
    """

    sigma: float = 1.0
    K0p: float = DEFAULT_KP_N_M
    K0v: float = DEFAULT_KV_N_S_M
    wp: float = 0.1
    wv: float = 10.0
    nu: float | None = None
    default_Kp_N_m: float = DEFAULT_KP_N_M
    default_Kv_N_s_m: float = DEFAULT_KV_N_S_M
    execution: str = "learned"
    pfactor_ref_N_m: float = 100.0
    covariance: str = "diagonal"
    gmr_max_components: int = 64
    gmr_selection: str = "lodo"
    gmr_K_min_N_m: float = 0.0
    gmr_mass_kg: float = 6.5
    gmr_min_std_m: float = 1e-4
    gmr_fit_steps: int = 200
    gmr_seed: int = 0

    def __post_init__(self):
        if self.execution not in ("learned", "pfactor"):
            raise ValueError(f"method parameter execution must be 'learned' or 'pfactor', got {self.execution!r}")
        if self.covariance not in ("diagonal", "full"):
            raise ValueError(
                f"method parameter covariance must be 'diagonal' (the paper) or 'full' (full 3x3 "
                f"per arm), got {self.covariance!r}"
            )
        if self.gmr_selection not in ("lodo", "bic"):
            raise ValueError(
                f"method parameter gmr_selection must be 'lodo' (leave one demo out) or 'bic', got "
                f"{self.gmr_selection!r}"
            )
        for name, low in (("gmr_max_components", 1), ("gmr_fit_steps", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"method parameter {name} must be an integer >= {low}, got {v!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None or f.name in ("execution", "covariance", "gmr_selection"):
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"method parameter {f.name} must be a finite number, got {v!r}")
            if f.name in ("sigma", "default_Kp_N_m", "pfactor_ref_N_m", "gmr_mass_kg", "gmr_min_std_m") and v <= 0:
                raise ValueError(f"method parameter {f.name} must be > 0, got {v}")
            if v < 0:
                raise ValueError(f"method parameter {f.name} must be >= 0, got {v}")

    @classmethod
    def from_dict(cls, d: dict | None) -> "LearnerSettings":
        d = dict(d or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown method parameter(s) {unknown}; known: {sorted(names)}")
        return cls(**d)

    def to_dict(self) -> dict:
        return asdict(self)
