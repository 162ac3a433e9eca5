"""One damped Gauss-Newton (Levenberg-Marquardt) loop for the kinematic tasks of a frame.

A task is a residual ``r(q) = t - f(q)`` (target minus a kinematic function
of the joint angles ``q``, rad), its Jacobian ``J = df/dq`` and a convergence
test. Two tasks, all in the base frame:

* :class:`PositionTask`: ``r = p_des - p(q)`` (m), ``J`` the 3 linear rows
  (m/rad); met when ``|r| < position_tolerance``.
* :class:`PoseTask`: ``r = [p_des - p; R log3(R^T R_des)]`` (m, rad: the
  world-frame orientation error of lab eq. 1), the full 6 rows; met when
  both parts are within their tolerances.

Each iteration at ``q``, with ``J = U diag(s) V^T``:

    dq = V diag(s / (s^2 + lambda)) U^T r

(``lambda`` from :func:`damping`: Levenberg-Marquardt plus singularity
damping), capped at ``max_step`` (Euclidean), then an Armijo line search on
``|r|``, whose slope along the capped step is
``-scale sum(s gain (U^T r)^2) / |r|``. The loop stops when the task is met at
the top of an iteration; when a full step shorter than ``step_tolerance``
lands where the residual alone shows the task met (the next step would be of
second order); or at a stationary point of ``|r|`` (``stationary``): no step
lowers it (line-search failure, ``|J^T r| < stationarity_tolerance``), or its
relative decrease falls below ``stall_tolerance``.
"""
from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from base_controllers.components.inverse_kinematics.ik_numerics import backtrack, cap_step, damping
from base_controllers.components.inverse_kinematics.ik_settings import IKSettings
from base_controllers.utils.math_tools import svd

__all__ = ["GaussNewtonResult", "PoseTask", "PositionTask", "Task", "solve_gauss_newton"]

_LOG = logging.getLogger(__name__)
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Task(ABC):
    """A residual of one frame of ``model`` (base frame), evaluated on ``data``; see the module docstring."""

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int, settings: IKSettings) -> None:
        self.model, self.data, self.frame_id, self.settings = model, data, frame_id, settings

    def residual(self, q: np.ndarray) -> np.ndarray:
        """``r(q)`` (forward kinematics on ``data``)."""
        pin.forwardKinematics(self.model, self.data, q)
        return self._residual(pin.updateFramePlacement(self.model, self.data, self.frame_id), q)

    def linearise(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(J, r)`` at ``q``: the task Jacobian (rows of the LOCAL_WORLD_ALIGNED frame Jacobian) and residual."""
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, LWA)
        return self._rows(J6), self._residual(pin.updateFramePlacement(self.model, self.data, self.frame_id), q)

    @abstractmethod
    def _residual(self, placement: pin.SE3, q: np.ndarray) -> np.ndarray:
        """``r`` from the frame's placement at ``q``."""

    @abstractmethod
    def _rows(self, J6: np.ndarray) -> np.ndarray:
        """``J`` from the 6 x n frame Jacobian."""

    @abstractmethod
    def met(self, r: np.ndarray) -> bool:
        """Whether the task is solved at residual ``r``."""


class PositionTask(Task):
    """``r = p_des - p(q)`` (m): the frame's position, 3 linear Jacobian rows."""

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int, settings: IKSettings,
                 p_des: np.ndarray) -> None:
        super().__init__(model, data, frame_id, settings)
        self.p_des = p_des

    def _residual(self, placement: pin.SE3, q: np.ndarray) -> np.ndarray:
        return self.p_des - placement.translation

    def _rows(self, J6: np.ndarray) -> np.ndarray:
        return J6[:3]

    def met(self, r: np.ndarray) -> bool:
        return r.dot(r) < self.settings.position_tolerance ** 2


class PoseTask(Task):
    """``r = [p_des - p; R log3(R^T R_des)]`` (m, rad): position and world-frame orientation error, 6 rows."""

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int, settings: IKSettings,
                 p_des: np.ndarray, R_des: np.ndarray) -> None:
        super().__init__(model, data, frame_id, settings)
        self.p_des, self.R_des = p_des, R_des

    def _residual(self, placement: pin.SE3, q: np.ndarray) -> np.ndarray:
        R = placement.rotation
        return np.concatenate((self.p_des - placement.translation, R.dot(pin.log3(R.T.dot(self.R_des)))))

    def _rows(self, J6: np.ndarray) -> np.ndarray:
        return J6

    def met(self, r: np.ndarray) -> bool:
        st = self.settings
        return r[:3].dot(r[:3]) < st.position_tolerance ** 2 and r[3:].dot(r[3:]) < st.orientation_tolerance ** 2


@dataclass
class GaussNewtonResult:
    """End of :func:`solve_gauss_newton`: configuration (rad), residual there, and how the loop ended."""

    q: np.ndarray
    residual: np.ndarray
    met: bool
    stationary: bool
    iterations: int


def solve_gauss_newton(task: Task, q: np.ndarray, settings: IKSettings, verbose: bool = False) -> GaussNewtonResult:
    """Damped Gauss-Newton on ``task`` from ``q`` (rad); see the module docstring for the iteration."""
    st = settings
    stationary = met = False
    iteration = 0
    r = trial = np.zeros(0)  # the residual at q, and at the line search's last trial

    def error_of(q_trial: np.ndarray) -> float:
        nonlocal trial
        trial = task.residual(q_trial)
        return math.sqrt(trial.dot(trial))

    for iteration in range(1, st.max_iterations + 1):
        J, r = task.linearise(q)
        if task.met(r):
            met = True
            break
        en = math.sqrt(r.dot(r))
        U, s, Vt = svd(J, False)
        ue = U.T.dot(r)
        gain = s / (s * s + damping(s[-1], en, st))
        dq = (gain * ue).dot(Vt)
        scale = cap_step(dq, st.max_step)
        slope = -scale * (s * gain * ue).dot(ue) / en
        alpha = 0.0
        if math.sqrt((s * ue).dot(s * ue)) >= st.stationarity_tolerance:
            alpha = backtrack(lambda a: error_of(q + a * dq), en, slope, st)
        if alpha == 0.0:
            stationary = True
            break
        if verbose:
            _LOG.debug("IK %s iter %d: |r| %.3e alpha %.3g |dq| %.3e", type(task).__name__, iteration, en, alpha,
                       math.sqrt(dq.dot(dq)))
        q = q + alpha * dq
        r = trial  # the line search's last evaluation is at q
        if task.met(r):
            if alpha == 1.0 and dq.dot(dq) < st.step_tolerance ** 2:
                met = True
                break
        elif en - math.sqrt(r.dot(r)) <= st.stall_tolerance * en:
            stationary = True
            break
    else:
        r = task.residual(q)
        met = task.met(r)
    return GaussNewtonResult(q, r, met, stationary, iteration)
