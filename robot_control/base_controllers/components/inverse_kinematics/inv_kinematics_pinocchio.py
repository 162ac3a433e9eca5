"""Numerical inverse kinematics of a fixed-base arm on Pinocchio (Locosim's ``robotKinematics``).

Every position and rotation is expressed in the robot's base frame (Pinocchio's
world, i.e. ``base_link`` of the mounted UR5): subtract the base offset from
world-frame targets first. Joint angles are in rad, positions in m.

Method: Newton iterations with a line search (lab L1-2.6), warm-started from
the guess ``q0``.

* 3D task, ``e = p_des - p(q)``, LOCAL_WORLD_ALIGNED linear Jacobian ``J`` (3x6).

  - Postural task on (the lab's choice, ``q_postural = q0``): the redundancy
    is resolved with strict priority: the solution is a configuration of the
    solution set ``{q : p(q) = p_des}`` locally closest to ``q_postural``. This
    is the limit ``w_postural -> 0`` of Locosim's weighted least squares
    ``|e|^2 + w^2 |q_postural - q|^2``, whose minimiser misses the target by
    ``O(w^2)`` (micrometres for ``w = 1e-3``); hence ``w_postural`` has no
    further effect here. Solved by SQP: the range-space step ``J^+ e`` plus
    the null-space Newton step of the postural cost with the exact Hessian of
    the Lagrangian (kinematic Hessian built from the joint axes), globalised
    by an Armijo line search on the exact penalty
    ``1/2 |q_postural - q|^2 + mu |e|`` with a second-order correction. Each
    iteration aims at most ``max_task_step`` closer to the target, so a far
    target is approached along the straight line with the posture optimised
    on the way; where the linearised task cannot remove the error (unreachable
    target, singularity) the iteration takes the position-only step. (The
    plain Gauss-Newton null-space step ``J^+ e + N (q_p - q)`` cycles when
    ``q_p`` is far from the solution set: the constraint curvature times the
    multiplier outweighs the identity Hessian.)
  - Postural task off: damped Gauss-Newton (Levenberg-Marquardt), the
    solution nearest the guess.

* 6D task, ``e = [p_des - p; e_o]`` with the world-frame orientation error
  ``e_o = R log3(R^T R_des)`` (lab eq. 1) and the full 6x6 Jacobian:
  damped Gauss-Newton (Levenberg-Marquardt) with a line search on ``|e|``.

* Damping (:func:`damping`): Levenberg-Marquardt ``error_damping |e|^2``
  bounds the steps far from the target and vanishes near it; singularity
  damping (Nakamura / Chiaverini) rises below ``singular_value_threshold``,
  faded out as the error vanishes so that a target reachable only near a
  singularity still converges. Every step is also capped at ``max_step``
  (Euclidean norm): no configuration, singular or not, produces a large
  joint jump.

* When no step lowers the error (line-search failure, stalled progress, or
  ``|J^T e|`` vanishing) with the target unmet, the solver is at a stationary
  point of the error: for an unreachable target, the configuration closest
  to it (``out_of_workspace``). Far cold starts of the 6D task can also end
  in a local minimum, as with any Newton method: warm-start it.

* Warm start: a call stops as soon as a full Newton step of at most
  ``step_tolerance`` lands within the tolerances (the next step would be
  second order), so a warm-started call on a slowly moving target costs one
  Jacobian, one SVD and one forward kinematics. A postural call whose guess
  and posture are the configuration and posture that the previous call
  verified optimal (both tolerances met there, as when a controller holds a
  still set-point) only compares the new target with that configuration's
  position: the optimality of a configuration does not depend on the
  target, so the answer is the one a full check would give.

* Chord steps (postural task): a regular SQP iteration keeps its
  factorisation of the KKT system (SVD of ``J``, Lagrangian Hessian,
  reduced Hessian) and its multiplier. A later call that starts within
  ``chord_radius`` of where it was factorised first takes Newton steps with
  that matrix and residuals exact at each iterate (the Lagrangian gradient
  ``(q_postural - q) - J(q)^T nu`` and the task error), under the same
  merit, step-length and tolerance tests as the full iteration. The
  solution is the same (the residuals are exact; only the convergence is
  linear instead of quadratic): a target moving slowly, as the admittance's
  set-point, costs a Jacobian and a few products a tick instead of an SVD
  and a Hessian. When they do not meet the tolerance quickly, the full
  solver goes on from the last iterate.

* The result is wrapped per joint by multiples of 2 pi to the value nearest
  the guess inside the joint limits.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from base_controllers.utils.math_tools import svd

__all__ = ["IKSettings", "damping", "postural_lagrangian_hessian", "robotKinematics", "wrap_to_limits"]

_LOG = logging.getLogger(__name__)
_TWO_PI = 2.0 * math.pi
_INV_TWO_PI = 1.0 / _TWO_PI
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True)
class IKSettings:
    """Tuning of :class:`robotKinematics` (units in brackets)."""

    #: Position accuracy that counts as converged [m].
    position_tolerance: float = 1e-7
    #: Orientation accuracy that counts as converged (6D task) [rad].
    orientation_tolerance: float = 1e-7
    #: Norm of the postural gradient in the null space that counts as converged [rad].
    postural_tolerance: float = 1e-6
    #: A full step at most this long that lands within tolerance ends the solve [rad].
    step_tolerance: float = 2e-3
    #: ``|J^T e|`` below which an unmet target is a stationary point [m^2/rad].
    stationarity_tolerance: float = 1e-12
    #: Relative decrease of the error (and merit) per iteration below which an unmet target has stalled.
    stall_tolerance: float = 1e-9
    #: Newton iterations per call.
    max_iterations: int = 200
    #: Largest task-error reduction aimed at per postural-SQP iteration [m]: far targets are
    #: approached along the straight line, with the posture optimised on the way.
    max_task_step: float = 0.05
    #: Largest joint step per iteration, Euclidean norm [rad].
    max_step: float = 0.5
    #: Singular value below which damping starts [m/rad, or mixed for 6D].
    singular_value_threshold: float = 0.04
    #: Damping at a zero singular value and an error of at least ``damping_error_scale`` [same, squared].
    max_damping: float = 1e-3
    #: Task error below which the singularity damping fades out quadratically [m].
    damping_error_scale: float = 0.01
    #: Levenberg-Marquardt damping per squared task error [1/rad^2].
    error_damping: float = 1.0
    #: Share of the position error the linearised task cannot remove above which an SQP
    #: iteration takes the position-only step instead (unreachable targets, singularities) [1].
    infeasible_ratio: float = 0.5
    #: Floor on the eigenvalues of the postural task's reduced Hessian [1].
    min_reduced_curvature: float = 0.1
    #: Margin of the exact-penalty weight over the multiplier estimate [rad^2/m].
    penalty_margin: float = 1.0
    #: Armijo sufficient-decrease constant.
    armijo: float = 1e-4
    #: Line-search step reduction factor.
    line_search_factor: float = 0.5
    #: Line-search reductions before an iteration gives up.
    max_line_search_steps: int = 30
    #: Largest distance (Euclidean) of a warm start from the configuration where the last regular
    #: SQP iteration factorised its KKT system, for a chord step to reuse that factorisation [rad];
    #: 0 turns chord steps off.
    chord_radius: float = 1e-3

    def __post_init__(self) -> None:
        positive = ("position_tolerance", "orientation_tolerance", "postural_tolerance", "step_tolerance",
                    "stationarity_tolerance", "stall_tolerance", "max_task_step", "max_step",
                    "singular_value_threshold", "max_damping", "damping_error_scale", "error_damping",
                    "min_reduced_curvature", "penalty_margin", "armijo", "infeasible_ratio")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"IKSettings.{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.chord_radius) and self.chord_radius >= 0.0):
            raise ValueError(f"IKSettings.chord_radius must be finite and >= 0, got {self.chord_radius!r}")
        if not 0.0 < self.line_search_factor < 1.0:
            raise ValueError(f"IKSettings.line_search_factor must be in (0, 1), got {self.line_search_factor!r}")
        for name in ("max_iterations", "max_line_search_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"IKSettings.{name} must be >= 1, got {getattr(self, name)!r}")


def damping(sigma_min: float, error_norm: float, settings: IKSettings, levenberg: bool = True) -> float:
    """Damping ``lambda`` of the least-squares gain ``s / (s^2 + lambda)``.

    Singularity damping (Nakamura / Chiaverini), zero while
    ``sigma_min >= singular_value_threshold`` and below it
    ``max_damping (1 - (sigma_min / threshold)^2) min(1, |e| / damping_error_scale)^2``;
    plus, when ``levenberg``, ``error_damping |e|^2`` (Levenberg-Marquardt after
    Sugihara 2011: bounds the step far from the target, vanishes near it).
    Every gain is at most ``1 / (2 sqrt(lambda))``.
    """
    lam = settings.error_damping * error_norm * error_norm if levenberg else 0.0
    threshold = settings.singular_value_threshold
    if sigma_min < threshold:
        ratio = sigma_min / threshold
        fade = min(1.0, error_norm / settings.damping_error_scale)
        lam += settings.max_damping * (1.0 - ratio * ratio) * fade * fade
    return lam


def wrap_to_limits(q: np.ndarray, q_guess: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, bool]:
    """Each angle shifted by k 2 pi to the value nearest ``q_guess`` within [lower, upper] (rad).

    Returns a new array and whether every joint found a value within its
    limits (a joint that cannot is clipped, from its value nearest the guess).
    """
    shift = q_guess - q
    if shift.dot(shift) < math.pi * math.pi:  # no joint is half a turn from the guess: no wrap
        wrapped = q.copy()
    else:
        wrapped = q + _TWO_PI * np.round(shift * _INV_TWO_PI)
    if ((wrapped >= lower) & (wrapped <= upper)).all():
        return wrapped, True
    fixed = np.where(wrapped < lower, wrapped + _TWO_PI * np.ceil((lower - wrapped) * _INV_TWO_PI), wrapped)
    fixed = np.where(fixed > upper, fixed - _TWO_PI * np.ceil((fixed - upper) * _INV_TWO_PI), fixed)
    ok = (fixed >= lower) & (fixed <= upper)
    if ok.all():
        return fixed, True
    return np.where(ok, fixed, np.clip(wrapped, lower, upper)), False


#: Most chord steps per call, and the error ratio each must reach for the next to be taken.
CHORD_STEPS = 3
CHORD_CONTRACTION = 0.1
#: Upper-triangular masks with 0.5 on the diagonal, by size: ``M + M.T`` of a masked matrix mirrors its upper part.
_HALF_UPPER_MASKS: dict[int, np.ndarray] = {}
#: Pinocchio joint models the solvers support (1-DoF revolute).
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def postural_lagrangian_hessian(J6: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Hessian ``I + sum_i nu_i d2p_i/(dq_j dq_k)`` (6x6) of the postural task's Lagrangian.

    ``J6`` is the LOCAL_WORLD_ALIGNED frame Jacobian of a chain of revolute
    joints (linear rows first, joint axes ``a_k`` in the angular rows), ``nu``
    the multiplier of the position constraint (rad^2/m). Uses
    ``d2p/(dq_j dq_k) = a_min(j,k) x Jlin_max(j,k)``, hence
    ``nu . (a_j x Jlin_k) = (nu x a_j) . Jlin_k = G[j, k]`` for ``j <= k``.
    """
    n = J6.shape[1]
    half_upper = _HALF_UPPER_MASKS.get(n)
    if half_upper is None:
        half_upper = _HALF_UPPER_MASKS[n] = np.triu(np.ones((n, n))) - 0.5 * np.eye(n)
    G = pin.skew(nu).dot(J6[3:]).T.dot(J6[:3])
    G *= half_upper
    H = G + G.T
    H.flat[:: n + 1] += 1.0
    return H


def _solve_floored(M: np.ndarray, rhs: np.ndarray, floor: float) -> np.ndarray:
    """``M^-1 rhs`` for a symmetric 3x3 ``M`` whose eigenvalues are first raised to at least ``floor``.

    Fast path: when ``M - floor I`` is positive definite (Sylvester's
    criterion), ``M`` itself is solved by its adjugate.
    """
    (a, b, c), (_, d, f), (_, _, g) = M.tolist()
    ad, dd, gd = a - floor, d - floor, g - floor
    if ad > 0.0 and ad * dd - b * b > 0.0 and \
            ad * (dd * gd - f * f) - b * (b * gd - f * c) + c * (b * f - dd * c) > 0.0:
        c00, c01, c02 = d * g - f * f, c * f - b * g, b * f - c * d
        c11, c12, c22 = a * g - c * c, b * c - a * f, a * d - b * b
        inv_det = 1.0 / (a * c00 + b * c01 + c * c02)
        r0, r1, r2 = rhs.tolist()
        return np.array([(c00 * r0 + c01 * r1 + c02 * r2) * inv_det,
                         (c01 * r0 + c11 * r1 + c12 * r2) * inv_det,
                         (c02 * r0 + c12 * r1 + c22 * r2) * inv_det])
    eigval, eigvec = np.linalg.eigh(M)
    return eigvec.dot(eigvec.T.dot(rhs) / np.maximum(eigval, floor))


def _is_finite(vec: np.ndarray) -> bool:
    """True when no entry is NaN or infinite (and none is absurdly large, > 1e150)."""
    return math.isfinite(vec.dot(vec))


def _float_copy(value: object, size: int) -> np.ndarray | None:
    """A new float (size,) array of ``value``'s entries if there are ``size`` of them, all finite; else None.

    A float64 array of that shape is copied without numpy's conversion machinery.
    """
    if type(value) is np.ndarray and value.dtype == _FLOAT64 and value.shape == (size,):
        vec = value.copy()
    else:
        vec = np.array(value, dtype=float).reshape(-1)
        if vec.shape != (size,):
            return None
    return vec if _is_finite(vec) else None


@dataclass(frozen=True)
class _VerifiedOptimum:
    """A configuration ``q`` (rad, a list) where the postural solver verified both tolerances for posture
    ``q_post`` (a list: compared exactly, as Python floats).

    ``position`` is the frame's position there (m, base frame), as the
    solver's check computed it, under ``settings``. Optimality for the posture (the null-space
    gradient) depends on ``q`` and ``q_post`` only, not on the target.
    """

    settings: IKSettings
    frame_id: int
    q: list[float]
    q_post: list[float]
    position: np.ndarray

    def holds(self, settings: IKSettings, frame_id: int, q: np.ndarray, q_post: np.ndarray) -> bool:
        """Whether a call with these settings, frame, guess and posture starts exactly at this optimum."""
        return settings is self.settings and frame_id == self.frame_id and q.tolist() == self.q and \
            q_post.tolist() == self.q_post


class _Factorisation:
    """The KKT system of a regular postural SQP iteration at ``q`` (rad), kept for chord steps.

    ``J = U diag(1 / gain) Vr`` (3x6 position Jacobian, base frame), ``Zt``
    the orthonormal basis of its null space (rows), ``W`` the Lagrangian
    Hessian, ``H = Zt W Zt^T`` the reduced Hessian (floored when solved) and
    ``nu`` the multiplier estimate (rad^2/m) at the configuration the
    iteration stepped to, updated by each chord step.
    """

    __slots__ = ("settings", "frame_id", "q", "U", "gain", "Vr", "Zt", "W", "H", "nu")

    def __init__(self, settings: IKSettings, frame_id: int, q: np.ndarray, U: np.ndarray, gain: np.ndarray,
                 Vr: np.ndarray, Zt: np.ndarray, W: np.ndarray, H: np.ndarray, nu: np.ndarray) -> None:
        self.settings, self.frame_id, self.q = settings, frame_id, q
        self.U, self.gain, self.Vr, self.Zt, self.W, self.H, self.nu = U, gain, Vr, Zt, W, H, nu

    def near(self, settings: IKSettings, frame_id: int, q: np.ndarray) -> bool:
        """Whether a call with these settings and frame starts within ``chord_radius`` of ``self.q``."""
        if settings is not self.settings or frame_id != self.frame_id:
            return False
        d = q - self.q
        return d.dot(d) <= settings.chord_radius * settings.chord_radius


class robotKinematics:
    """Inverse kinematics of ``robot`` (a chain of revolute joints) for ``ee_frame`` or any frame,
    base frame (Locosim's API).

    Owns its ``pin.Data``. After each call, ``iterations`` and ``error_norm``
    (task error at the returned configuration, m or mixed m/rad) describe the solve.
    """

    def __init__(self, robot: pin.RobotWrapper, ee_frame: str, settings: IKSettings | None = None) -> None:
        joints = [joint.shortname() for joint in robot.model.joints[1:]]
        if any(name not in _REVOLUTE for name in joints):
            raise ValueError(f"robotKinematics supports chains of 1-DoF revolute joints, got {joints}")
        self.robot = robot
        self.model: pin.Model = robot.model
        self.data: pin.Data = self.model.createData()
        self.ee_frame = ee_frame
        self.settings = settings or IKSettings()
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
        self._optimum: _VerifiedOptimum | None = None
        self._factorisation: _Factorisation | None = None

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
        passes its q0). ``postural_task=False``: the damped least-squares
        solution nearest the guess. ``w_postural`` (>= 0) and
        ``use_error_as_termination_criteria`` are kept for Locosim's
        signature: the postural task has strict priority below the position
        task (module docstring) and the solver always stops on the task error.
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
        if not postural_task:
            q, success, stationary = self._solve_position(p_des, fid, q_guess, verbose)
            return self._finish(q, q_guess, success, stationary, wrap, verbose)
        q_post = self._joint_vector(q_postural, self._neutral, "q_postural")
        optimum = self._optimum
        if optimum is not None and optimum.holds(self.settings, fid, q_guess, q_post):
            error = p_des - optimum.position
            en = math.sqrt(error.dot(error))
            if en < self.settings.position_tolerance:  # the optimum was returned unwrapped, within the limits
                self.iterations = 1
                self.error_norm = en
                if verbose:
                    _LOG.info("IK: at the verified optimum of the last call, error %.3e", en)
                return q_guess.copy(), True, False
        self._optimum = None
        q_start = q_guess
        factorisation = self._factorisation
        if factorisation is not None and factorisation.near(self.settings, fid, q_guess):
            q_start, done = self._chord_steps(factorisation, p_des, fid, q_guess, q_post)
            if done:
                if verbose:
                    _LOG.info("IK: %d chord step(s), error %.3e", self.iterations, self.error_norm)
                return self._finish(q_start, q_guess, True, False, wrap, False)
        chord_steps = self.iterations if q_start is not q_guess else 0
        q, success, stationary = self._solve_position_postural(p_des, fid, q_start, q_post, verbose)
        self.iterations += chord_steps
        q_out, success, out_of_workspace = self._finish(q, q_guess, success, stationary, wrap, verbose)
        verified = self._optimum
        if verified is not None and not (success and q_out.tolist() == verified.q):
            self._optimum = None  # wrapped or clipped: the verified configuration is not the answer
        return q_out, success, out_of_workspace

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
        q, success, stationary = self._solve_pose(p_des, R_des, fid, q_guess, verbose)
        return self._finish(q, q_guess, success, stationary, wrap, verbose)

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

    def _finish(self, q: np.ndarray, q_guess: np.ndarray, success: bool, stationary: bool,
                wrap: bool, verbose: bool) -> tuple[np.ndarray, bool, bool]:
        if not wrap or self._needs_no_wrap(q, q_guess):
            q = q.copy()
        else:
            q, inside = wrap_to_limits(q, q_guess, self._lower, self._upper)
            if not inside:
                success = False
                _LOG.warning("IK solution outside the joint limits, clipped to %s", q)
        if verbose:
            _LOG.info("IK: %d iterations, error %.3e, success %s, stationary %s",
                      self.iterations, self.error_norm, success, stationary)
        return q, success, stationary and not success

    def _capped(self, dq: np.ndarray) -> float:
        """Scale ``dq`` in place to at most ``max_step`` (Euclidean); returns the factor applied."""
        norm2 = dq.dot(dq)
        limit = self.settings.max_step
        if norm2 <= limit * limit:
            return 1.0
        scale = limit / math.sqrt(norm2)
        dq *= scale
        return scale

    def _backtrack(self, merit_of_alpha: Callable[[float], float], merit0: float, slope: float,
                   first: float = 1.0) -> float:
        """Largest ``alpha = first beta^k`` with Armijo decrease of ``merit_of_alpha``; 0.0 if none."""
        st = self.settings
        alpha = first
        for _ in range(st.max_line_search_steps):
            if merit_of_alpha(alpha) <= merit0 + st.armijo * alpha * slope:
                return alpha
            alpha *= st.line_search_factor
        return 0.0

    # ------------------------------------------------------------- solvers

    def _solve_position(self, p_des: np.ndarray, fid: int, q: np.ndarray,
                        verbose: bool) -> tuple[np.ndarray, bool, bool]:
        """3D task without posture: damped Gauss-Newton. Returns (q, success, stationary)."""
        st = self.settings
        model, data = self.model, self.data
        tol, tol_step2, stall = st.position_tolerance, st.step_tolerance ** 2, st.stall_tolerance
        stationary = False
        en = math.inf
        iteration = 0
        last_err = np.zeros(3)

        def error_of(q_trial: np.ndarray) -> float:
            pin.forwardKinematics(model, data, q_trial)
            np.subtract(p_des, pin.updateFramePlacement(model, data, fid).translation, out=last_err)
            return math.sqrt(last_err.dot(last_err))

        for iteration in range(1, st.max_iterations + 1):
            J = pin.computeFrameJacobian(model, data, q, fid, _LWA)[:3]
            e = p_des - pin.updateFramePlacement(model, data, fid).translation
            en = math.sqrt(e.dot(e))
            if en < tol:
                break
            U, s, Vt = svd(J, False)
            ue = U.T.dot(e)
            gain = s / (s * s + damping(s[-1], en, st))
            dq = (gain * ue).dot(Vt)
            scale = self._capped(dq)
            slope = -scale * (s * gain * ue).dot(ue) / en
            alpha = 0.0
            if math.sqrt((s * ue).dot(s * ue)) >= st.stationarity_tolerance:
                alpha = self._backtrack(lambda a: error_of(q + a * dq), en, slope)
            if alpha == 0.0:
                stationary = True
                break
            if verbose:
                _LOG.debug("IK iter %d: |e| %.3e alpha %.3g |dq| %.3e", iteration, en, alpha, math.sqrt(dq.dot(dq)))
            q = q + alpha * dq
            en_new = math.sqrt(last_err.dot(last_err))  # the line search's last evaluation is at q
            if en_new < tol and alpha == 1.0 and dq.dot(dq) < tol_step2:
                en = en_new
                break
            if en - en_new <= stall * en:
                en = en_new
                stationary = en >= tol
                break
        else:
            en = error_of(q)
        self.iterations = iteration
        self.error_norm = en
        return q, en < tol, stationary

    def _solve_position_postural(self, p_des: np.ndarray, fid: int, q: np.ndarray, q_post: np.ndarray,
                                 verbose: bool) -> tuple[np.ndarray, bool, bool]:
        """3D task with posture: SQP on ``min 1/2 |q - q_post|^2 s.t. p(q) = p_des``.

        Per iteration: damped range-space step ``J^+ e``; null-space Newton step
        of the postural cost with the Lagrangian Hessian (reduced-Hessian
        eigenvalues floored at ``min_reduced_curvature``); Armijo line search on
        ``1/2 |q_post - q|^2 + mu |e|`` (``mu`` above the QP multiplier) with a
        second-order correction; if that fails, the position-only step with a
        line search on ``|e|``. Returns (q, success, stationary).
        """
        st = self.settings
        model, data = self.model, self.data
        tol, tol_post2, tol_step2 = st.position_tolerance, st.postural_tolerance ** 2, st.step_tolerance ** 2
        stall, infeasible2, max_task_step = st.stall_tolerance, st.infeasible_ratio ** 2, st.max_task_step
        armijo, floor = st.armijo, st.min_reduced_curvature
        stationary = False
        mu = 0.0
        en = math.inf
        iteration = 0
        last_err = np.zeros(3)
        self._factorisation = None

        def error_of(q_trial: np.ndarray) -> float:
            pin.forwardKinematics(model, data, q_trial)
            np.subtract(p_des, pin.updateFramePlacement(model, data, fid).translation, out=last_err)
            return math.sqrt(last_err.dot(last_err))

        def merit_of(q_trial: np.ndarray) -> float:
            dz = q_post - q_trial
            return 0.5 * dz.dot(dz) + mu * error_of(q_trial)

        for iteration in range(1, st.max_iterations + 1):
            factorisation = None
            J6 = pin.computeFrameJacobian(model, data, q, fid, _LWA)
            position = pin.updateFramePlacement(model, data, fid).translation
            e = p_des - position
            en = math.sqrt(e.dot(e))
            z = q_post - q
            U, s, Vt = svd(J6[:3])
            Vr, Zt = Vt[:3], Vt[3:]
            Vz = Vt.dot(z)
            reduced_gradient = Vz[3:]
            if en < tol and reduced_gradient.dot(reduced_gradient) < tol_post2:
                self._optimum = _VerifiedOptimum(st, fid, q.tolist(), q_post.tolist(), position.copy())
                break
            ue = U.T.dot(e)
            lam = damping(s[2], en, st, levenberg=False)
            if lam == 0.0:  # regular configuration: exact pseudo-inverse, the linearised task is solvable
                gain = 1.0 / s
                feasible = True
                descent = en * en  # e . J J^+ e = |U^T e|^2
            else:
                gain = s / (s * s + lam)
                descent = (s * gain * ue).dot(ue)
                # Share of the error the linearised constraint cannot remove (near singular directions).
                residual = (1.0 - s * gain) * ue
                feasible = en < tol or residual.dot(residual) <= infeasible2 * en * en
            half_zz = 0.5 * z.dot(z)
            merit = half_zz + mu * en
            alpha = 0.0
            if feasible:
                clamp = min(1.0, max_task_step / en) if en > 0.0 else 1.0
                dq_range = ((clamp * gain if clamp != 1.0 else gain) * ue).dot(Vr)
                W = postural_lagrangian_hessian(J6, U.dot(gain * Vz[:3]))
                ZW = Zt.dot(W)
                H = ZW.dot(Zt.T)
                y = _solve_floored(H, reduced_gradient - ZW.dot(dq_range), floor)
                dq = dq_range + y.dot(Zt)
                nu_qp = U.dot(gain * Vr.dot(z - W.dot(dq)))
                mu = max(mu, math.sqrt(nu_qp.dot(nu_qp)) + st.penalty_margin)
                if lam == 0.0 and clamp == 1.0:
                    factorisation = _Factorisation(st, fid, q, U, gain, Vr, Zt, W, H, nu_qp)
                merit = half_zz + mu * en
                scale = self._capped(dq)
                # Directional derivative of the merit along dq; e . J dq = scale * clamp * descent >= 0.
                slope = -z.dot(dq) - (mu * scale * clamp * descent / en if en > 0.0 else 0.0)
                if slope < 0.0:
                    q_new = q + dq
                    if merit_of(q_new) <= merit + armijo * slope:
                        alpha = 1.0
                    else:
                        q_soc = q_new + (gain * U.T.dot(last_err)).dot(Vr)
                        if merit_of(q_soc) <= merit + armijo * slope:
                            q_new, alpha = q_soc, 1.0
                        else:
                            alpha = self._backtrack(lambda a: merit_of(q + a * dq), merit, slope,
                                                    first=st.line_search_factor)
                            q_new = q + alpha * dq
            if alpha == 0.0 and en >= tol and math.sqrt((s * ue).dot(s * ue)) >= st.stationarity_tolerance:
                # Position task alone, Levenberg-Marquardt damped: always a descent direction of |e|.
                gain = s / (s * s + damping(s[2], en, st))
                dq = (gain * ue).dot(Vr)
                scale = self._capped(dq)
                alpha = self._backtrack(lambda a: error_of(q + a * dq), en, -scale * (s * gain * ue).dot(ue) / en)
                q_new = q + alpha * dq
            if alpha == 0.0:
                stationary = en >= tol
                break
            if verbose:
                _LOG.debug("IK postural iter %d: |e| %.3e |Z^T z| %.3e alpha %.3g mu %.3g", iteration, en,
                           math.sqrt(reduced_gradient.dot(reduced_gradient)), alpha, mu)
            q = q_new
            self._factorisation = factorisation if alpha == 1.0 else None
            en_new = math.sqrt(last_err.dot(last_err))  # the line search's last evaluation is at q
            if en_new < tol and alpha == 1.0 and dq.dot(dq) < tol_step2:
                en = en_new
                break
            dz = q_post - q
            if en_new >= tol and en - en_new <= stall * en and \
                    merit - (0.5 * dz.dot(dz) + mu * en_new) <= stall * merit:
                en = en_new
                stationary = True
                break
        else:
            en = error_of(q)
        self.iterations = iteration
        self.error_norm = en
        return q, en < tol, stationary

    def _chord_steps(self, kkt: _Factorisation, p_des: np.ndarray, fid: int, q: np.ndarray,
                     q_post: np.ndarray) -> tuple[np.ndarray, bool]:
        """Newton steps on the KKT conditions of the postural task with a kept factorisation.

        The residuals are exact at each iterate: the Lagrangian gradient
        ``g = (q_post - q) - J(q)^T nu`` and the task error ``e``; only the
        KKT matrix ``[W J^T; J 0]`` is the one factorised within
        ``chord_radius`` of the start (a chord method: the same solution,
        with linear instead of quadratic convergence). A step is kept, and
        ``nu`` updated, when it is short (``step_tolerance``) and passes the
        Armijo test of the SQP's merit function; the steps go on while each
        divides the error by at least ``1 / CHORD_CONTRACTION``, at most
        ``CHORD_STEPS`` of them. Returns ``(q, done)``: done when ``q`` meets
        ``position_tolerance``; otherwise ``q`` is the last kept iterate, for
        the full solver to go on from (also when the start already meets the
        target: the full solver verifies the posture there).
        """
        st = self.settings
        model, data = self.model, self.data
        tol = st.position_tolerance
        J6 = pin.computeFrameJacobian(model, data, q, fid, _LWA)
        e = p_des - pin.updateFramePlacement(model, data, fid).translation
        en = math.sqrt(e.dot(e))
        if not tol <= en <= st.max_task_step:
            return q, False
        U, gain, Vr, Zt, W = kkt.U, kkt.gain, kkt.Vr, kkt.Zt, kkt.W
        for step in range(1, CHORD_STEPS + 1):
            J = J6[:3]
            z = q_post - q
            g = z - kkt.nu.dot(J)
            dq_range = (gain * U.T.dot(e)).dot(Vr)
            y = _solve_floored(kkt.H, Zt.dot(g - W.dot(dq_range)), st.min_reduced_curvature)
            dq = dq_range + y.dot(Zt)
            if dq.dot(dq) >= st.step_tolerance * st.step_tolerance:
                return q, False
            nu = kkt.nu + U.dot(gain * Vr.dot(g - W.dot(dq)))
            mu = math.sqrt(nu.dot(nu)) + st.penalty_margin
            slope = -z.dot(dq) - mu * e.dot(J.dot(dq)) / en
            if slope >= 0.0:
                return q, False
            q_new = q + dq
            J6 = pin.computeFrameJacobian(model, data, q_new, fid, _LWA)
            e_new = p_des - pin.updateFramePlacement(model, data, fid).translation
            en_new = math.sqrt(e_new.dot(e_new))
            dz = q_post - q_new
            if 0.5 * dz.dot(dz) + mu * en_new > 0.5 * z.dot(z) + mu * en + st.armijo * slope:
                return q, False
            kkt.nu = nu
            self.iterations = step
            self.error_norm = en_new
            if en_new < tol:
                return q_new, True
            if en_new > CHORD_CONTRACTION * en:
                return q_new, False
            q, e, en = q_new, e_new, en_new
        return q, False

    def _solve_pose(self, p_des: np.ndarray, R_des: np.ndarray, fid: int, q: np.ndarray,
                    verbose: bool) -> tuple[np.ndarray, bool, bool]:
        """6D task: damped Gauss-Newton on ``[p_des - p; R log3(R^T R_des)]``. Returns (q, success, stationary)."""
        st = self.settings
        model, data = self.model, self.data
        log3 = pin.log3
        tol_p2, tol_o2, tol_step2 = st.position_tolerance ** 2, st.orientation_tolerance ** 2, st.step_tolerance ** 2
        stall = st.stall_tolerance
        stationary = False
        e = np.empty(6)
        iteration = 0

        def pose_error(placement: pin.SE3) -> None:
            R = placement.rotation
            np.subtract(p_des, placement.translation, out=e[:3])
            e[3:] = R.dot(log3(R.T.dot(R_des)))

        def error_of(q_trial: np.ndarray) -> float:
            pin.forwardKinematics(model, data, q_trial)
            pose_error(pin.updateFramePlacement(model, data, fid))
            return math.sqrt(e.dot(e))

        def within() -> bool:
            return e[:3].dot(e[:3]) < tol_p2 and e[3:].dot(e[3:]) < tol_o2

        for iteration in range(1, st.max_iterations + 1):
            J = pin.computeFrameJacobian(model, data, q, fid, _LWA)
            pose_error(pin.updateFramePlacement(model, data, fid))
            if within():
                break
            en = math.sqrt(e.dot(e))
            U, s, Vt = svd(J)
            ue = U.T.dot(e)
            gain = s / (s * s + damping(s[-1], en, st))
            dq = (gain * ue).dot(Vt)
            scale = self._capped(dq)
            slope = -scale * (s * gain * ue).dot(ue) / en
            alpha = 0.0
            if math.sqrt((s * ue).dot(s * ue)) >= st.stationarity_tolerance:
                alpha = self._backtrack(lambda a: error_of(q + a * dq), en, slope)
            if alpha == 0.0:
                error_of(q)
                stationary = True
                break
            if verbose:
                _LOG.debug("IK6 iter %d: |e| %.3e alpha %.3g |dq| %.3e", iteration, en, alpha, math.sqrt(dq.dot(dq)))
            q = q + alpha * dq
            if within():  # e was last evaluated at q
                if alpha == 1.0 and dq.dot(dq) < tol_step2:
                    break
            elif en - math.sqrt(e.dot(e)) <= stall * en:
                stationary = True
                break
        else:
            error_of(q)
        self.iterations = iteration
        self.error_norm = math.sqrt(e.dot(e))
        return q, within(), stationary
