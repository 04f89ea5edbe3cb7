"""Parameters of the sculpting world (paper 000, Sec. IV-A): the admittance device and the media.

Plain frozen dataclasses with their range checks; the model they parameterise is documented in
:mod:`lfd.sim.sculpt.device`, which re-exports them. :mod:`lfd.config` builds the ``sim.device`` and
``sim.medium`` schemas from them without importing the simulator (this module imports only the
standard library).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields

__all__ = [
    "DeviceParams",
    "MediumParams",
    "ClayParams",
    "ViscoelasticParams",
    "CoupledClayParams",
    "MEDIA",
    "DemonstratorParams",
    "SensorParams",
]


@dataclass(frozen=True)
class DeviceParams:
    """Admittance-control parameters of the 2-DOF device (paper 000, Sec. IV-A).

    Attributes
    ----------
    mass_kg, damping_Ns_m, stiffness_N_m : float
        Virtual mass ``M``, damping ``D`` and stiffness ``K`` (same in both
        directions).
    dt_s : float
        Control/sampling period (1 kHz).
    x_max_m, v_max_m_s : float
        Divergence thresholds on |position| and |velocity|.
    """

    mass_kg: float = 40.0
    damping_Ns_m: float = 30.0
    stiffness_N_m: float = 10.0
    dt_s: float = 1e-3
    x_max_m: float = 0.5
    v_max_m_s: float = 1.0

    def __post_init__(self):
        for name in ("mass_kg", "dt_s", "x_max_m", "v_max_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"DeviceParams.{name} must be a finite number > 0, got {v!r}")
        for name in ("damping_Ns_m", "stiffness_N_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"DeviceParams.{name} must be a finite number >= 0, got {v!r}")


_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def _check_medium(obj, signed: tuple[str, ...] = (), positive: tuple[str, ...] = ()) -> None:
    """Range checks of a medium's constants (messages name the class and field)."""
    cls = type(obj).__name__
    if not isinstance(obj.name, str) or not _NAME.match(obj.name):
        raise ValueError(f"{cls}.name must be a lower-case identifier (it names result directories), got {obj.name!r}")
    for f in fields(obj):
        if f.name == "name":
            continue
        v = getattr(obj, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{cls}.{f.name} must be a finite number, got {v!r}")
        if f.name not in signed and v < 0:
            raise ValueError(f"{cls}.{f.name} must be a finite number >= 0, got {v!r}")
        if f.name in positive and v <= 0:
            raise ValueError(f"{cls}.{f.name} must be > 0")


@dataclass(frozen=True)
class MediumParams:
    """Plasticine (visco-plastic clay) constants, SI units; see :mod:`lfd.sim.sculpt.device` for the model.

    ``name`` labels the medium (``sim/medium=clay``); results of a medium other
    than the default clay land in ``medium=<name>`` directories.
    """

    name: str = "clay"
    w: float = 0.010
    e: float = 0.002
    p_y: float = 1.0e5
    tau_y: float = 1.5e4
    tau_w: float = 2.0e3
    mu_p: float = 1.0e3
    delta: float = 1.0e-3
    mu_c: float = 0.3
    rho: float = 1.8e3
    l_c: float = 0.01
    v_0: float = 1.0e-3

    def __post_init__(self):
        _check_medium(self, positive=("delta", "v_0"))

    def reaction(self, x_n: float, xd_n: float, xd_p: float, xdd_p: float = 0.0) -> tuple[float, float]:
        """Medium reaction ``(f_env,n, f_env,p)`` in N for the given tool state."""
        d = x_n if x_n > 0.0 else 0.0
        if d == 0.0:
            return 0.0, 0.0
        s_n = math.tanh(xd_n / self.v_0)
        a_tip = self.w * self.e
        f_yield_n = self.p_y * a_tip * (s_n if s_n > 0.0 else 0.0) + 2.0 * self.tau_w * self.w * d * s_n
        c_n = self.mu_p * (a_tip + 2.0 * self.w * d) / self.delta
        f_n = -(f_yield_n + c_n * xd_n)
        s_p = math.tanh(xd_p / self.v_0)
        c_p = self.mu_p * self.w * d / self.delta
        m_chip = self.rho * self.w * d * self.l_c
        f_p = -((2.0 * self.tau_y * self.w * d + self.mu_c * abs(f_yield_n)) * s_p + c_p * xd_p) - m_chip * xdd_p
        return f_n, f_p


ClayParams = MediumParams


@dataclass(frozen=True)
class ViscoelasticParams:
    """A smooth Kelvin-Voigt medium (soft silicone gel): spring + the clay's viscosity, no yield, no Coulomb term.

    Attributes (SI units): ``w``, ``e`` blade width and edge thickness (the
    clay's tool); ``E`` Young's modulus (Pa) and ``nu`` Poisson's ratio;
    ``mu`` (Pa s) and ``delta`` (m) the viscous boundary layer (the clay's
    ``mu_p`` and ``delta``). See :mod:`lfd.sim.sculpt.device`.
    """

    name: str = "viscoelastic"
    w: float = 0.010
    e: float = 0.002
    E: float = 3.0e4
    nu: float = 0.5
    mu: float = 1.0e3
    delta: float = 1.0e-3

    def __post_init__(self):
        _check_medium(self, positive=("delta", "E"))
        if self.nu > 0.5:
            raise ValueError(f"ViscoelasticParams.nu must be a finite number in [0, 0.5], got {self.nu!r}")

    @property
    def k_e(self) -> float:
        """Normal contact stiffness (N/m) of the blade edge, ``2/sqrt(pi) E* sqrt(A_tip)``."""
        return 2.0 / math.sqrt(math.pi) * self.E / (1.0 - self.nu**2) * math.sqrt(self.w * self.e)

    def reaction(self, x_n: float, xd_n: float, xd_p: float, xdd_p: float = 0.0) -> tuple[float, float]:
        """Medium reaction ``(f_env,n, f_env,p)`` in N; linear in the velocities at a fixed depth."""
        d = x_n if x_n > 0.0 else 0.0
        if d == 0.0:
            return 0.0, 0.0
        c_n = self.mu * (self.w * self.e + 2.0 * self.w * d) / self.delta
        c_p = self.mu * self.w * d / self.delta
        return -(self.k_e * d + c_n * xd_n), -(c_p * xd_p)


@dataclass(frozen=True)
class CoupledClayParams(MediumParams):
    """The clay plus the cutting thrust: the chip pushes the tool up while engraving (Merchant).

    ``rake_deg`` is the blade's rake angle (degrees, 0 = perpendicular to the
    surface; negative = scraping); the friction angle is ``atan(mu_c)``.
    """

    name: str = "coupled_clay"
    rake_deg: float = 0.0

    def __post_init__(self):
        _check_medium(self, signed=("rake_deg",), positive=("delta", "v_0"))
        if not -60.0 <= self.rake_deg <= 60.0:
            raise ValueError(
                f"CoupledClayParams.rake_deg must be a finite number in [-60, 60] degrees, got {self.rake_deg!r}"
            )

    @property
    def thrust_ratio(self) -> float:
        """``tan(beta - alpha)``: thrust per unit cutting force."""
        return math.tan(math.atan(self.mu_c) - math.radians(self.rake_deg))

    def reaction(self, x_n: float, xd_n: float, xd_p: float, xdd_p: float = 0.0) -> tuple[float, float]:
        f_n, f_p = MediumParams.reaction(self, x_n, xd_n, xd_p, xdd_p)
        d = x_n if x_n > 0.0 else 0.0
        if d == 0.0:
            return f_n, f_p
        f_c = 2.0 * self.tau_y * self.w * d * math.tanh(xd_p / self.v_0) + self.mu_p * self.w * d / self.delta * xd_p
        return f_n - self.thrust_ratio * abs(f_c), f_p


#: The media of the Hydra group ``sim/medium`` (file name -> parameter class).
MEDIA = {"clay": MediumParams, "viscoelastic": ViscoelasticParams, "coupled_clay": CoupledClayParams}


@dataclass(frozen=True)
class DemonstratorParams:
    """The human demonstrator of the sculpting demos (:mod:`lfd.sim.sculpt.teacher`). Units in the names."""

    reaction_delay_s: float = 0.12
    kp_N_m: float = 2000.0
    kd_Ns_m: float = 400.0
    ki_N_ms: float = 2000.0
    motor_noise_N: float = 0.02
    motor_noise_rel: float = 0.02
    motor_noise_cutoff_Hz: float = 8.0
    speed_jitter: float = 0.05
    depth_jitter: float = 0.02
    dwell_s: float = 0.4

    def __post_init__(self):
        for k in ("reaction_delay_s", "motor_noise_N", "motor_noise_rel", "speed_jitter", "depth_jitter", "dwell_s"):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) >= 0):
                raise ValueError(f"demonstrator.{k} must be a finite number >= 0, got {getattr(self, k)!r}")
        if not (math.isfinite(self.ki_N_ms) and self.ki_N_ms >= 0):
            raise ValueError(f"demonstrator.ki_N_ms must be a finite number >= 0, got {self.ki_N_ms!r}")
        for k in ("kp_N_m", "kd_Ns_m", "motor_noise_cutoff_Hz"):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) > 0):
                raise ValueError(f"demonstrator.{k} must be a finite number > 0, got {getattr(self, k)!r}")


@dataclass(frozen=True)
class SensorParams:
    """The device's sensors (:mod:`lfd.sim.sculpt.teacher`). Units in the names."""

    encoder_resolution_m: float = 1e-6
    force_noise_N: float = 0.01
    force_resolution_N: float = 1e-3
    filter_cutoff_Hz: float = 20.0

    def __post_init__(self):
        for k in ("encoder_resolution_m", "force_noise_N", "force_resolution_N"):
            if not (math.isfinite(getattr(self, k)) and getattr(self, k) >= 0):
                raise ValueError(f"sensors.{k} must be a finite number >= 0, got {getattr(self, k)!r}")
        if not (math.isfinite(self.filter_cutoff_Hz) and self.filter_cutoff_Hz > 0):
            raise ValueError(f"sensors.filter_cutoff_Hz must be a finite number > 0, got {self.filter_cutoff_Hz!r}")
