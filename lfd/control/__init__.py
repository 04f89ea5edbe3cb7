"""Controllers on plain numpy arrays (paper 001, Sec. VI); the worlds of :mod:`lfd.sim` call them.

* :mod:`lfd.control.plan`: :class:`ControllerPlan`, the time-indexed task-space command
  (targets, feed-forward forces, stiffness and damping, grip) a teacher or a learned policy
  hands to a world;
* :mod:`lfd.control.laws`: the variable-impedance law (eq. (2)), its stable-PD form for a hand,
  the force and torque limits, the Jacobian-transpose torque with a null-space posture term and
  the joint-space torque law (Sec. VI-D);
* :mod:`lfd.control.gains`: gain broadcasting, PD matrices and the joint-space gains
  ``Kθ = Jᵀ K J + Kθ_pd`` (:func:`to_joint_space`, Sec. VI-D);
* :mod:`lfd.control.pfactor`: :func:`pfactor`, the stiffness fraction by which the authors'
  execution code scales the robot's default PD gains.

numpy only: no simulator, no pybullet.
"""

from .gains import as_gain_matrix, pd_matrix, to_joint_space
from .laws import clip_torque, impedance_law, joint_torque, limit_norm, stable_pd_force, task_space_torque
from .pfactor import pfactor
from .plan import ControllerPlan

__all__ = [
    "ControllerPlan",
    "as_gain_matrix",
    "pd_matrix",
    "to_joint_space",
    "impedance_law",
    "stable_pd_force",
    "limit_norm",
    "clip_torque",
    "task_space_torque",
    "joint_torque",
    "pfactor",
]
