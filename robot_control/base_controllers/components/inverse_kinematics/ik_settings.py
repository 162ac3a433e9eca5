"""Tuning of the inverse kinematics (:class:`IKSettings`): tolerances, step bounds, damping, line search.

Units are in brackets. ``J`` is the task Jacobian (position rows in m/rad,
orientation rows in rad/rad), ``e`` the task error (m, or rad for the 6D
task's orientation part). Every field is checked on construction: a bad value
raises :class:`ValueError` naming it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["IKSettings"]

_POSITIVE = ("position_tolerance", "orientation_tolerance", "postural_tolerance", "step_tolerance",
             "stationarity_tolerance", "stall_tolerance", "max_task_step", "max_step", "singular_value_threshold",
             "max_damping", "damping_error_scale", "error_damping", "min_reduced_curvature", "penalty_margin",
             "armijo", "infeasible_ratio")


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
    #: 0 turns chord steps off (:mod:`.warm_start`).
    chord_radius: float = 1e-3

    def __post_init__(self) -> None:
        for name in _POSITIVE:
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
