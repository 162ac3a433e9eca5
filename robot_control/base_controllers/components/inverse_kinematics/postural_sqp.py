"""The 3D task with the postural task at strict priority: SQP on ``min 1/2 |q_postural - q|^2 s.t. p(q) = p_des``.

Positions in m (base frame), angles in rad. At ``q``, with ``e = p_des - p(q)``,
``z = q_postural - q``, the LOCAL_WORLD_ALIGNED linear Jacobian
``J = U diag(s) [Vr; Zt]`` (``Zt``: orthonormal rows spanning its null space):

* range-space step ``dq_r = Vr^T diag(gain) U^T e`` (``gain = 1 / s``, or
  ``s / (s^2 + lambda)`` damped near a singularity), aiming at most
  ``max_task_step`` closer to the target, so a far target is approached along
  the straight line with the posture optimised on the way;
* null-space Newton step ``dq_n = Zt^T y`` on the postural cost with the exact
  Hessian of the Lagrangian ``W = I + sum_i nu_i d2p_i/dq2``
  (:func:`postural_lagrangian_hessian`, multiplier estimate
  ``nu = U diag(gain) Vr z``): ``y = H^-1 (Zt z - Zt W dq_r)`` with the
  reduced Hessian ``H = Zt W Zt^T``, eigenvalues floored at
  ``min_reduced_curvature``;
* Armijo line search on the exact penalty ``1/2 |z|^2 + mu |e|`` (``mu`` kept
  above the QP multiplier ``|nu_qp|`` by ``penalty_margin``), with a
  second-order correction (one more range-space step from the trial point)
  before backtracking;
* where the linearised task cannot remove the error (share above
  ``infeasible_ratio``: unreachable target, singularity) or the SQP step
  fails, the position-only Levenberg-Marquardt step with a line search on ``|e|``.

Converged when ``|e| < position_tolerance`` and ``|Zt z| < postural_tolerance``
(first-order optimality: ``z`` has no null-space component), or after a full
step shorter than ``step_tolerance`` that lands within ``position_tolerance``.
(The plain Gauss-Newton null-space step ``J^+ e + N z`` cycles when
``q_postural`` is far from the solution set: the constraint curvature times
the multiplier outweighs the identity Hessian.)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from base_controllers.components.inverse_kinematics.gauss_newton import LWA, GaussNewtonResult
from base_controllers.components.inverse_kinematics.ik_numerics import (
    backtrack,
    cap_step,
    damping,
    postural_lagrangian_hessian,
    solve_eigen,
    symmetric_eigen,
)
from base_controllers.components.inverse_kinematics.ik_settings import IKSettings
from base_controllers.utils.math_tools import svd

__all__ = ["KKTFactorisation", "PosturalResult", "solve_postural"]

_LOG = logging.getLogger(__name__)


@dataclass
class KKTFactorisation:
    """The KKT system of a regular SQP iteration (no damping, no clamp) at ``q`` (rad).

    ``J = U diag(1 / gain) Vr`` (the 3x6 position Jacobian, base frame),
    ``Zt`` the orthonormal basis (rows) of its null space, ``W`` the
    Lagrangian Hessian, ``H = Zt W Zt^T`` the reduced Hessian (floored when
    solved) and ``nu`` the multiplier estimate (rad^2/m) at the configuration
    the iteration stepped to.
    """

    q: np.ndarray
    U: np.ndarray
    gain: np.ndarray
    Vr: np.ndarray
    Zt: np.ndarray
    W: np.ndarray
    H: np.ndarray
    nu: np.ndarray
    #: ``symmetric_eigen(H)``: the iteration's own, else computed by the first :meth:`solve_reduced`.
    eigen: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)

    def solve_reduced(self, rhs: np.ndarray, floor: float) -> np.ndarray:
        """``solve_floored(H, rhs, floor)``; H's eigen-decomposition is computed once (the chord steps reuse H)."""
        if self.eigen is None:
            self.eigen = symmetric_eigen(self.H)
        return solve_eigen(self.eigen, rhs, floor)


@dataclass
class PosturalResult(GaussNewtonResult):
    """:class:`GaussNewtonResult` of the SQP, plus what a warm start can reuse.

    ``verified_position``: the frame's position (m) when the solve stopped at
    a configuration where it checked both tolerances (an optimum for the
    posture whatever the target), else None. ``factorisation``: the KKT
    system of the last iteration when it was regular and took its full step.
    """

    verified_position: np.ndarray | None
    factorisation: KKTFactorisation | None


def solve_postural(
    model: pin.Model,
    data: pin.Data,
    frame_id: int,
    p_des: np.ndarray,
    q: np.ndarray,
    q_postural: np.ndarray,
    settings: IKSettings,
    verbose: bool = False,
) -> PosturalResult:
    """SQP from ``q`` (rad) for the position ``p_des`` (m) of ``frame_id`` and the posture ``q_postural`` (rad).

    ``met``: the position tolerance reached; ``stationary``: stopped, unmet,
    where no step lowers the error (for an unreachable target, the closest
    configuration).
    """
    st = settings
    tol = st.position_tolerance
    stationary = False
    mu = 0.0
    iteration = 0
    e = np.zeros(3)
    verified: np.ndarray | None = None
    kept: KKTFactorisation | None = None

    def error_of(q_trial: np.ndarray) -> float:
        nonlocal e
        pin.forwardKinematics(model, data, q_trial)
        e = p_des - pin.updateFramePlacement(model, data, frame_id).translation
        return math.sqrt(e.dot(e))

    def merit_of(q_trial: np.ndarray) -> float:
        dz = q_postural - q_trial
        return 0.5 * dz.dot(dz) + mu * error_of(q_trial)

    for iteration in range(1, st.max_iterations + 1):
        J6 = pin.computeFrameJacobian(model, data, q, frame_id, LWA)
        position = pin.updateFramePlacement(model, data, frame_id).translation.copy()
        e = p_des - position
        en = math.sqrt(e.dot(e))
        z = q_postural - q
        U, s, Vt = svd(J6[:3])
        Vr, Zt = Vt[:3], Vt[3:]
        Vz = Vt.dot(z)
        reduced_gradient = Vz[3:]
        if en < tol and reduced_gradient.dot(reduced_gradient) < st.postural_tolerance**2:
            verified = position
            break
        ue = U.T.dot(e)
        lam = damping(s[2], en, st, levenberg=False)
        gain = s / (s * s + lam)
        descent = (s * gain * ue).dot(ue)  # e . J dq_r, per unit clamp
        residual = (1.0 - s * gain) * ue  # the share of e the linearised task cannot remove
        feasible = en < tol or residual.dot(residual) <= (st.infeasible_ratio * en) ** 2
        half_zz = 0.5 * z.dot(z)
        merit = half_zz + mu * en
        alpha = 0.0
        factorisation = None
        if feasible:
            clamp = min(1.0, st.max_task_step / en) if en > 0.0 else 1.0
            dq_range = (clamp * gain * ue).dot(Vr)
            W = postural_lagrangian_hessian(J6, U.dot(gain * Vz[:3]))
            ZW = Zt.dot(W)
            H = ZW.dot(Zt.T)
            eigen = symmetric_eigen(H)
            y = solve_eigen(eigen, reduced_gradient - ZW.dot(dq_range), st.min_reduced_curvature)
            dq = dq_range + y.dot(Zt)
            nu_qp = U.dot(gain * Vr.dot(z - W.dot(dq)))
            mu = max(mu, math.sqrt(nu_qp.dot(nu_qp)) + st.penalty_margin)
            if lam == 0.0 and clamp == 1.0:
                factorisation = KKTFactorisation(q, U, gain, Vr, Zt, W, H, nu_qp, eigen)
            merit = half_zz + mu * en
            scale = cap_step(dq, st.max_step)
            # Directional derivative of the merit along dq; e . J dq = scale clamp descent >= 0.
            slope = -z.dot(dq) - (mu * scale * clamp * descent / en if en > 0.0 else 0.0)
            if slope < 0.0:
                q_new = q + dq
                if merit_of(q_new) <= merit + st.armijo * slope:
                    alpha = 1.0
                else:
                    q_soc = q_new + (gain * U.T.dot(e)).dot(Vr)  # second-order correction
                    if merit_of(q_soc) <= merit + st.armijo * slope:
                        q_new, alpha = q_soc, 1.0
                    else:
                        alpha = backtrack(
                            lambda a: merit_of(q + a * dq),  # noqa: B023  (called here)
                            merit,
                            slope,
                            st,
                            first=st.line_search_factor,
                        )
                        q_new = q + alpha * dq
        if alpha == 0.0 and en >= tol and math.sqrt((s * ue).dot(s * ue)) >= st.stationarity_tolerance:
            # Position task alone, Levenberg-Marquardt damped: always a descent direction of |e|.
            gain = s / (s * s + damping(s[2], en, st))
            dq = (gain * ue).dot(Vr)
            scale = cap_step(dq, st.max_step)
            alpha = backtrack(lambda a: error_of(q + a * dq), en, -scale * (s * gain * ue).dot(ue) / en, st)  # noqa: B023
            q_new = q + alpha * dq
        if alpha == 0.0:
            e = p_des - position  # the line searches left the error of their last trial in e
            stationary = en >= tol
            break
        if verbose:
            _LOG.debug(
                "IK postural iter %d: |e| %.3e |Z^T z| %.3e alpha %.3g mu %.3g",
                iteration,
                en,
                math.sqrt(reduced_gradient.dot(reduced_gradient)),
                alpha,
                mu,
            )
        q = q_new
        kept = factorisation if alpha == 1.0 else None
        en_new = math.sqrt(e.dot(e))  # the line search's last evaluation is at q
        if en_new < tol and alpha == 1.0 and dq.dot(dq) < st.step_tolerance**2:
            break
        dz = q_postural - q
        if (
            en_new >= tol
            and en - en_new <= st.stall_tolerance * en
            and merit - (0.5 * dz.dot(dz) + mu * en_new) <= st.stall_tolerance * merit
        ):
            stationary = True
            break
    else:
        error_of(q)
    return PosturalResult(q, e, math.sqrt(e.dot(e)) < tol, stationary, iteration, verified, kept)
