"""What one postural IK call leaves for the next: the controller's warm starts at 1 kHz (:class:`WarmStart`).

A controller calls the postural IK every tick with the last answer as the
guess and a set-point that stands still or moves by micrometres. Two facts
about the SQP of :mod:`.postural_sqp` make most of those calls cheap, with
the answer a full solve would give:

* Verified optimum. Optimality for the posture (``|Zt (q_postural - q)| <
  postural_tolerance``) depends on ``q`` and ``q_postural`` only, not on the
  target. When the last call stopped at a configuration where it checked
  both tolerances, and the new call starts exactly there (guess and posture
  equal to that call's: the controller fed its answer back), the solve
  reduces to comparing the new target with that configuration's position:
  within ``position_tolerance`` the answer is the guess, as a full check
  would find in its first iteration (no Jacobian, no SVD).
* Chord steps. A regular SQP iteration's KKT factorisation
  (:class:`.KKTFactorisation`) is kept; a call starting within
  ``chord_radius`` of where it was computed first takes Newton steps with
  that matrix and residuals exact at each iterate: the Lagrangian gradient
  ``g = (q_postural - q) - J(q)^T nu`` and the task error ``e``. Only the
  KKT matrix ``[W J^T; J 0]`` is old (a chord method: the same solution,
  linear instead of quadratic convergence). A step is kept, and ``nu``
  updated, when it is short (``step_tolerance``) and passes the SQP's Armijo
  test on ``1/2 |q_postural - q|^2 + mu |e|``; the steps go on while each
  divides the error by at least ``1 / CHORD_CONTRACTION``, at most
  ``CHORD_STEPS`` of them. Otherwise the full SQP goes on from the last
  iterate.

The state belongs to one :class:`robotKinematics`; it is cleared when its
settings change. A solver shared by two unrelated call sequences stays
correct, but loses both shortcuts.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from base_controllers.components.inverse_kinematics.gauss_newton import LWA, GaussNewtonResult
from base_controllers.components.inverse_kinematics.ik_settings import IKSettings
from base_controllers.components.inverse_kinematics.postural_sqp import (
    KKTFactorisation,
    PosturalResult,
    solve_postural,
)

__all__ = ["CHORD_CONTRACTION", "CHORD_STEPS", "WarmStart"]

#: Most chord steps per call, and the error ratio each must reach for the next to be taken.
CHORD_STEPS = 3
CHORD_CONTRACTION = 0.1


class WarmStart:
    """The verified optimum and the KKT factorisation of the last postural solve of one frame (see module)."""

    def __init__(self) -> None:
        self._frame_id = -1
        #: (configuration returned and verified optimal (rad), its posture (rad), both as lists of Python floats,
        #: compared exactly; its frame position (m)).
        self._optimum: tuple[list[float], list[float], np.ndarray] | None = None
        self._factorisation: KKTFactorisation | None = None

    def clear(self) -> None:
        """Forget both (new settings)."""
        self._optimum = None
        self._factorisation = None

    def solve(
        self,
        model: pin.Model,
        data: pin.Data,
        frame_id: int,
        p_des: np.ndarray,
        q_guess: np.ndarray,
        q_postural: np.ndarray,
        settings: IKSettings,
        verbose: bool = False,
    ) -> GaussNewtonResult:
        """:func:`solve_postural` from ``q_guess``, through the shortcuts when they apply; remembers the new ones."""
        if frame_id != self._frame_id:
            self.clear()
            self._frame_id = frame_id
        optimum, self._optimum = self._optimum, None
        # Exact equality (the guess is the answer fed back), on Python floats: numpy's comparison of six
        # numbers costs 2-3 us, as much as the rest of this shortcut.
        if optimum is not None and q_guess.tolist() == optimum[0] and q_postural.tolist() == optimum[1]:
            error = p_des - optimum[2]
            if error.dot(error) < settings.position_tolerance**2:
                self._optimum = optimum
                return GaussNewtonResult(q_guess, error, True, False, 1)
        q_start, chord_steps = q_guess, 0
        kkt = self._factorisation
        if kkt is not None and settings.chord_radius > 0.0:
            d = q_guess - kkt.q
            if d.dot(d) <= settings.chord_radius**2:
                chord = _chord_steps(model, data, frame_id, kkt, p_des, q_guess, q_postural, settings)
                if chord is not None and chord.met:
                    return chord
                if chord is not None:
                    q_start, chord_steps = chord.q, chord.iterations
        result = solve_postural(model, data, frame_id, p_des, q_start, q_postural, settings, verbose)
        self._remember(result, q_postural)
        result.iterations += chord_steps
        return result

    def returned(self, q: np.ndarray, success: bool) -> None:
        """The configuration the solver answered (after wrapping): the optimum holds only if it is that one."""
        if self._optimum is not None and not (success and q.tolist() == self._optimum[0]):
            self._optimum = None

    def _remember(self, result: PosturalResult, q_postural: np.ndarray) -> None:
        if result.verified_position is not None:
            self._optimum = (result.q.tolist(), q_postural.tolist(), result.verified_position)
        self._factorisation = result.factorisation


def _chord_steps(
    model: pin.Model,
    data: pin.Data,
    frame_id: int,
    kkt: KKTFactorisation,
    p_des: np.ndarray,
    q: np.ndarray,
    q_postural: np.ndarray,
    settings: IKSettings,
) -> GaussNewtonResult | None:
    """Chord steps from ``q`` with ``kkt`` (module docstring); None when not even one step is kept.

    ``met`` when an iterate meets ``position_tolerance`` (then it is the
    answer); otherwise ``q`` is the last kept iterate, for the full solver to
    go on from (also when the start already meets the target: the full
    solver verifies the posture there).
    """
    st = settings
    tol = st.position_tolerance
    J6 = pin.computeFrameJacobian(model, data, q, frame_id, LWA)
    e = p_des - pin.updateFramePlacement(model, data, frame_id).translation
    en = math.sqrt(e.dot(e))
    if not tol <= en <= st.max_task_step:
        return None
    U, gain, Vr, Zt, W = kkt.U, kkt.gain, kkt.Vr, kkt.Zt, kkt.W
    result = None
    for step in range(1, CHORD_STEPS + 1):
        J = J6[:3]
        z = q_postural - q
        g = z - kkt.nu.dot(J)
        dq_range = (gain * U.T.dot(e)).dot(Vr)
        y = kkt.solve_reduced(Zt.dot(g - W.dot(dq_range)), st.min_reduced_curvature)
        dq = dq_range + y.dot(Zt)
        if dq.dot(dq) >= st.step_tolerance**2:
            return result
        nu = kkt.nu + U.dot(gain * Vr.dot(g - W.dot(dq)))
        mu = math.sqrt(nu.dot(nu)) + st.penalty_margin
        slope = -z.dot(dq) - mu * e.dot(J.dot(dq)) / en
        if slope >= 0.0:
            return result
        q_new = q + dq
        J6 = pin.computeFrameJacobian(model, data, q_new, frame_id, LWA)
        e_new = p_des - pin.updateFramePlacement(model, data, frame_id).translation
        en_new = math.sqrt(e_new.dot(e_new))
        dz = q_postural - q_new
        if 0.5 * dz.dot(dz) + mu * en_new > 0.5 * z.dot(z) + mu * en + st.armijo * slope:
            return result
        kkt.nu = nu
        result = GaussNewtonResult(q_new, e_new, en_new < tol, False, step)
        if result.met or en_new > CHORD_CONTRACTION * en:
            return result
        q, e, en = q_new, e_new, en_new
    return result
