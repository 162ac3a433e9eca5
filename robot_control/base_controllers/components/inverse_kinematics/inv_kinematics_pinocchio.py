"""Numerical inverse kinematics of a fixed-base arm on Pinocchio (Locosim's ``robotKinematics``).

Every position and rotation is expressed in the robot's base frame (Pinocchio's
world, i.e. ``base_link`` of the mounted UR5): subtract the base offset from
world-frame targets first. Joint angles are in rad, positions in m. Newton
iterations with a line search (lab L1-2.6), warm-started from the guess ``q0``:

* 3D task with the postural task (``q_postural``; the lab's is q0): strict
  priority, the configuration of the solution set ``{q : p(q) = p_des}``
  locally closest to ``q_postural``, by SQP (:mod:`.postural_sqp`). This is
  the limit ``w -> 0`` of Locosim's weighted least squares
  ``|e|^2 + w^2 |q_postural - q|^2``, exact to ``position_tolerance``.
  ``w_postural`` is accepted (Locosim's signature) and has no effect: a
  weight ``w > 0`` only trades accuracy for the posture (the weighted
  minimiser misses the target by about ``w^2 |q - q_postural| / sigma_min``:
  6 um at Locosim's 1e-3 on exercise 1.3, 5 mm at 3e-2), and its
  Gauss-Newton iteration is ill-conditioned in the null space (Hessian
  ``w^2 I`` there: 200 iterations from exercise 1.3's start at 1e-3 without
  converging). The lab therefore has no ``w_postural`` parameter.
* 3D task without posture: damped Gauss-Newton (Levenberg-Marquardt), the
  solution nearest the guess (:class:`.PositionTask`).
* 6D task, ``e = [p_des - p; R log3(R^T R_des)]`` (lab eq. 1), full 6x6
  Jacobian: the same damped Gauss-Newton loop (:class:`.PoseTask`).

Damping, step cap and line search are in :mod:`.ik_numerics`, the tuning in
:class:`.IKSettings`. When no step lowers the error with the target unmet,
the solver is at a stationary point of the error: for an unreachable target,
the configuration closest to it (``out_of_workspace``). Far cold starts of the
6D task can end in a local minimum, as with any Newton method: warm-start it.
A warm-started call on a slowly moving target stops as soon as a full step of
at most ``step_tolerance`` lands within the tolerances (the next step would be
second order): typically one or two iterations. Postural calls go through a
:class:`.WarmStart`, the only state kept between calls: a call starting at the
optimum the last one verified only compares the target with its position,
and one starting near the last regular SQP iteration takes chord steps with
its KKT factorisation (same answers; in the lab's exercise 2.3 they halve the
IK's cost). The result is wrapped per joint by multiples of 2 pi to the value
nearest the guess inside the joint limits.
"""
from __future__ import annotations

import logging
import math

import numpy as np
import pinocchio as pin

from base_controllers.components.inverse_kinematics.gauss_newton import (
    GaussNewtonResult,
    PoseTask,
    PositionTask,
    solve_gauss_newton,
)
from base_controllers.components.inverse_kinematics.ik_numerics import (
    damping,
    postural_lagrangian_hessian,
    wrap_to_limits,
)
from base_controllers.components.inverse_kinematics.ik_settings import IKSettings
from base_controllers.components.inverse_kinematics.warm_start import WarmStart

__all__ = ["IKSettings", "damping", "postural_lagrangian_hessian", "robotKinematics", "wrap_to_limits"]

_LOG = logging.getLogger(__name__)
_FLOAT64 = np.dtype(np.float64)
#: Pinocchio joint models the solvers support (1-DoF revolute).
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def _float_copy(value: object, size: int) -> np.ndarray | None:
    """A new float (size,) array of ``value``'s entries if there are ``size`` of them, all finite; else None."""
    if type(value) is np.ndarray and value.dtype == _FLOAT64 and value.shape == (size,):
        vec = value.copy()  # without numpy's conversion machinery (about a microsecond)
    else:
        vec = np.array(value, dtype=float).reshape(-1)
        if vec.shape != (size,):
            return None
    return vec if math.isfinite(vec.dot(vec)) else None


class robotKinematics:
    """Inverse kinematics of ``robot`` (a chain of revolute joints) for ``ee_frame`` or any frame,
    base frame (Locosim's API).

    Owns its ``pin.Data`` and the :class:`.WarmStart` of its postural calls
    (cleared when ``settings`` is replaced). After each call, ``iterations``
    and ``error_norm`` (task error at the returned configuration, m or mixed
    m/rad) describe the solve.
    """

    def __init__(self, robot: pin.RobotWrapper, ee_frame: str, settings: IKSettings | None = None) -> None:
        joints = [joint.shortname() for joint in robot.model.joints[1:]]
        if any(name not in _REVOLUTE for name in joints):
            raise ValueError(f"robotKinematics supports chains of 1-DoF revolute joints, got {joints}")
        self.robot = robot
        self.model: pin.Model = robot.model
        self.data: pin.Data = self.model.createData()
        self.ee_frame = ee_frame
        self._warm_start = WarmStart()
        self._settings = settings or IKSettings()
        self.nq: int = self.model.nq
        self._frame_ids: dict[str, int] = {}
        self._frame_id(ee_frame)
        self._lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self._upper = np.array(self.model.upperPositionLimit, dtype=float)
        self._lower_list: list[float] = self._lower.tolist()
        self._upper_list: list[float] = self._upper.tolist()
        self._neutral = pin.neutral(self.model)
        self.iterations = 0
        self.error_norm = 0.0

    @property
    def settings(self) -> IKSettings:
        """The tuning; setting it clears the warm start."""
        return self._settings

    @settings.setter
    def settings(self, settings: IKSettings) -> None:
        if not isinstance(settings, IKSettings):
            raise TypeError(f"settings must be an IKSettings, got {settings!r}")
        self._settings = settings
        self._warm_start.clear()

    # ----------------------------------------------------------------- API

    def forwardKinematics(self, q: np.ndarray, frame_name: str | None = None) -> pin.SE3:
        """Placement of ``frame_name`` (default ``ee_frame``) in the base frame at ``q``."""
        fid = self._frame_id(frame_name or self.ee_frame)
        pin.forwardKinematics(self.model, self.data, self._joint_vector(q, self._neutral, "q"))
        return pin.updateFramePlacement(self.model, self.data, fid).copy()

    def endeffectorInverseKinematicsLineSearch(
        self,
        ee_pos_des: np.ndarray,
        frame_name: str,
        q0: np.ndarray | None = None,
        verbose: bool = False,
        use_error_as_termination_criteria: bool = False,
        postural_task: bool = True,
        w_postural: float = 1e-3,
        q_postural: np.ndarray | None = None,
        wrap: bool = True,
    ) -> tuple[np.ndarray, bool, bool]:
        """Joint angles placing ``frame_name`` at ``ee_pos_des`` (m, base frame).

        ``q0``: initial guess (default neutral). ``q_postural``: posture the
        redundancy is resolved toward (default neutral, as Locosim; the lab
        passes its q0), with strict priority below the position task.
        ``postural_task=False``: the damped least-squares solution nearest the
        guess. ``w_postural`` (checked finite and >= 0) and
        ``use_error_as_termination_criteria`` are kept for Locosim's
        signature and have no effect (module docstring): the solver always
        stops on the task error.
        Returns ``(q, ik_success, out_of_workspace)``: success when the target
        is met within ``position_tolerance``; ``out_of_workspace`` when the
        solver stopped, unsuccessful, at the configuration closest to the target.
        """
        del use_error_as_termination_criteria
        if not (math.isfinite(w_postural) and w_postural >= 0.0):
            raise ValueError(f"w_postural must be finite and >= 0, got {w_postural!r}")
        p_des = self._target(ee_pos_des)
        fid = self._frame_id(frame_name)
        q_guess = self._joint_vector(q0, self._neutral, "q0")
        if postural_task:
            q_post = self._joint_vector(q_postural, self._neutral, "q_postural")
            result = self._warm_start.solve(self.model, self.data, fid, p_des, q_guess, q_post, self.settings,
                                            verbose)
            q, success, out_of_workspace = self._finish(result, q_guess, wrap, verbose)
            self._warm_start.returned(q, success)
            return q, success, out_of_workspace
        else:
            result = solve_gauss_newton(PositionTask(self.model, self.data, fid, self.settings, p_des), q_guess,
                                        self.settings, verbose)
        return self._finish(result, q_guess, wrap, verbose)

    def endeffectorFrameInverseKinematicsLineSearch(
        self,
        ee_pos_des: np.ndarray,
        w_R_e_des: np.ndarray,
        frame_name: str,
        q0: np.ndarray | None = None,
        verbose: bool = False,
        wrap: bool = True,
    ) -> tuple[np.ndarray, bool, bool]:
        """Joint angles placing ``frame_name`` at ``ee_pos_des`` (m) with orientation ``w_R_e_des`` (base frame).

        6D task, no redundancy on a 6-DoF arm. Returns ``(q, ik_success,
        out_of_workspace)``; success needs both ``position_tolerance`` and
        ``orientation_tolerance``.
        """
        p_des = self._target(ee_pos_des)
        R_des = np.array(w_R_e_des, dtype=float)
        if R_des.shape != (3, 3) or not np.all(np.isfinite(R_des)) or \
                np.max(np.abs(R_des.T @ R_des - np.eye(3))) > 1e-6 or np.linalg.det(R_des) < 0.0:
            raise ValueError(f"w_R_e_des must be a 3x3 rotation matrix, got {w_R_e_des!r}")
        fid = self._frame_id(frame_name)
        q_guess = self._joint_vector(q0, self._neutral, "q0")
        result = solve_gauss_newton(PoseTask(self.model, self.data, fid, self.settings, p_des, R_des), q_guess,
                                    self.settings, verbose)
        return self._finish(result, q_guess, wrap, verbose)

    # ------------------------------------------------------------ helpers

    def _frame_id(self, frame_name: str) -> int:
        fid = self._frame_ids.get(frame_name)
        if fid is None:
            if not self.model.existFrame(frame_name):
                raise ValueError(f"unknown frame {frame_name!r} in model {self.model.name!r}")
            fid = self.model.getFrameId(frame_name)
            self._frame_ids[frame_name] = fid
        return fid

    def _joint_vector(self, value: np.ndarray | None, default: np.ndarray, name: str) -> np.ndarray:
        if value is None:
            return default.copy()
        vec = _float_copy(value, self.nq)
        if vec is None:
            raise ValueError(f"{name} must be {self.nq} finite joint angles (rad), got {value!r}")
        return vec

    @staticmethod
    def _target(value: np.ndarray) -> np.ndarray:
        vec = _float_copy(value, 3)
        if vec is None:
            raise ValueError(f"ee_pos_des must be 3 finite coordinates (m, base frame), got {value!r}")
        return vec

    def _needs_no_wrap(self, q: np.ndarray, q_guess: np.ndarray) -> bool:
        """True when every joint is within its limits and less than half a turn from the guess.

        :func:`wrap_to_limits` then returns ``q`` unchanged; this test runs on
        Python floats (numpy costs about a microsecond per call on six numbers).
        """
        pi = math.pi
        for value, guess, lower, upper in zip(q.tolist(), q_guess.tolist(), self._lower_list, self._upper_list):
            if not (lower <= value <= upper and -pi < guess - value < pi):
                return False
        return True

    def _finish(self, result: GaussNewtonResult, q_guess: np.ndarray, wrap: bool,
                verbose: bool) -> tuple[np.ndarray, bool, bool]:
        """Record the solve, wrap ``result.q`` near the guess; returns ``(q, ik_success, out_of_workspace)``."""
        self.iterations = result.iterations
        self.error_norm = math.sqrt(result.residual.dot(result.residual))
        success = result.met
        q = result.q
        if not wrap or self._needs_no_wrap(q, q_guess):
            q = q.copy()
        else:
            q, inside = wrap_to_limits(q, q_guess, self._lower, self._upper)
            if not inside:
                success = False
                _LOG.warning("IK solution outside the joint limits, clipped to %s", q)
        if verbose:
            _LOG.info("IK: %d iterations, error %.3e, success %s, stationary %s",
                      self.iterations, self.error_norm, success, result.stationary)
        return q, success, result.stationary and not success
