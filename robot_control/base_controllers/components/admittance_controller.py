"""Cartesian admittance at the end effector (lab section 2, Locosim's ``AdmittanceControl``).

The admittance model ``D dp' + K dp = F`` (spring-damper, lab eq. 2) is
discretised with the backward difference of the lab text (2.1):

    dp(k) = (D / dT + K)^-1 (F(k) + D dp(k-1) / dT)

with ``dT`` the control period. ``F`` (N) is the force the environment
applies at the end effector, world/base-aligned; ``dp`` (m) shifts the
end-effector set-point ``p_des`` (m, base frame, as the IK expects), and the
IK with the postural task (``q_postural``, the lab's q0) maps
``p_des + dp`` to joint references.

Guards: ``|dp|`` is saturated at ``max_displacement`` (m) and the stored state
is the saturated one, so nothing winds up; a non-finite force sample is
replaced by the last finite one, with a throttled warning.
"""
from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

__all__ = ["AdmittanceControl"]

_LOG = logging.getLogger(__name__)
_MISSING = object()


def _conf_value(conf: Any, key: str, default: Any = _MISSING) -> Any:
    """``conf[key]`` for a mapping, ``conf.key`` for a module or object; ``default`` when absent."""
    if isinstance(conf, dict):
        value = conf.get(key, default)
    else:
        value = getattr(conf, key, default)
    if value is _MISSING:
        raise ValueError(f"admittance configuration has no {key!r}")
    return value


def _gain_matrix(value: Any, name: str) -> np.ndarray:
    """A 3x3 float matrix from a scalar (times identity) or a 3x3 array; ValueError naming ``name``."""
    mat = np.array(value, dtype=float)
    if mat.ndim != 0 and mat.shape != (3, 3):
        raise ValueError(f"{name} must be a scalar or a 3x3 matrix, got {value!r}")
    if not np.all(np.isfinite(mat)):
        raise ValueError(f"{name} must be finite, got {mat.tolist()}")
    if mat.ndim == 0:
        mat = float(mat) * np.eye(3)
    scale = max(1.0, float(np.max(np.abs(mat))))
    if np.max(np.abs(mat - mat.T)) > 1e-9 * scale:
        raise ValueError(f"{name} must be symmetric, got {mat.tolist()}")
    return 0.5 * (mat + mat.T)


class AdmittanceControl:
    """Admittance model plus IK: force at the tool -> shifted set-point -> joint reference.

    ``ikin`` is a :class:`robotKinematics`; ``Kx`` (N/m) and ``Dx`` (N s/m) are
    scalars or 3x3 matrices (K symmetric positive definite, D symmetric
    positive semi-definite); ``conf`` is a dict or a module with ``dt`` (s)
    and optionally ``max_displacement`` (m, default 0.1), ``w_postural``
    (default 1e-3, passed on for Locosim's signature: the IK's postural task
    has strict priority and ignores it), ``q_0`` (default posture) and
    ``ee_frame`` (default the IK's end-effector frame).
    """

    #: Ignored non-finite force samples between two warnings (1 s at 1 kHz).
    WARN_EVERY = 1000

    def __init__(self, ikin: Any, Kx: Any, Dx: Any, conf: Any) -> None:
        self.ikin = ikin
        self.conf = conf
        self.dt = float(_conf_value(conf, "dt"))
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 s, got {self.dt!r}")
        self.max_displacement = float(_conf_value(conf, "max_displacement", 0.1))
        if math.isnan(self.max_displacement) or self.max_displacement <= 0.0:
            raise ValueError(f"max_displacement must be > 0 m, got {self.max_displacement!r}")
        self.w_postural = float(_conf_value(conf, "w_postural", 1e-3))
        self.ee_frame: str = _conf_value(conf, "ee_frame", getattr(ikin, "ee_frame", "tool0"))
        q_0 = _conf_value(conf, "q_0", None)
        self.q_postural = np.zeros(getattr(ikin, "nq", 6)) if q_0 is None else np.array(q_0, dtype=float)
        self._dp = np.zeros(3)
        self._force = np.zeros(3)
        self._ignored = 0
        #: IK outcome of the last :meth:`computeAdmittanceReference`.
        self.ik_success = True
        self.out_of_workspace = False
        self.setAdmittanceGains(Kx, Dx)

    # ------------------------------------------------------------------ gains

    def setAdmittanceGains(self, Kx: Any, Dx: Any) -> None:
        """Set the stiffness ``Kx`` (N/m) and damping ``Dx`` (N s/m); on a ValueError the old gains stay."""
        K = _gain_matrix(Kx, "Kx")
        D = _gain_matrix(Dx, "Dx")
        k_eig = np.linalg.eigvalsh(K)
        if k_eig[0] <= 0.0:
            raise ValueError(f"Kx must be positive definite, got eigenvalues {k_eig.tolist()}")
        d_eig = np.linalg.eigvalsh(D)
        if d_eig[0] < -1e-12 * max(1.0, d_eig[-1]):
            raise ValueError(f"Dx must be positive semi-definite, got eigenvalues {d_eig.tolist()}")
        D_dt = D / self.dt
        A_inv = np.linalg.inv(D_dt + K)
        self.Kx, self.Dx = K, D
        self._A_inv = A_inv
        self._B = A_inv @ D_dt

    def setPosturalTask(self, q_postural: Any) -> None:
        """Posture (rad) the IK resolves the redundancy toward."""
        q = np.array(q_postural, dtype=float).reshape(-1)
        if q.shape != self.q_postural.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"q_postural must be {self.q_postural.size} finite angles (rad), got {q_postural!r}")
        self.q_postural = q

    # ------------------------------------------------------------------ model

    @property
    def dp(self) -> np.ndarray:
        """Current set-point shift (m, base-aligned), a copy."""
        return self._dp.copy()

    def reset(self) -> None:
        """Zero the shift and the remembered force."""
        self._dp[:] = 0.0
        self._force[:] = 0.0
        self._ignored = 0

    def updateDisplacement(self, Fext: Any) -> np.ndarray:
        """One step of the discrete admittance for the force ``Fext`` (N); returns the new shift (m), a copy."""
        force = np.asarray(Fext, dtype=float).reshape(-1)
        if force.shape != (3,):
            raise ValueError(f"Fext must be 3 force components (N), got {Fext!r}")
        if math.isfinite(force.dot(force)):
            self._force[:] = force
            self._ignored = 0
        else:
            if self._ignored % self.WARN_EVERY == 0:
                _LOG.warning("non-finite contact force %s ignored, using the last valid one %s",
                             force.tolist(), self._force.tolist())
            self._ignored += 1
        dp = self._A_inv.dot(self._force) + self._B.dot(self._dp)
        norm2 = dp.dot(dp)
        limit = self.max_displacement
        if norm2 > limit * limit:
            dp *= limit / math.sqrt(norm2)
        self._dp = dp
        return dp.copy()

    def computeAdmittanceReference(self, Fext: Any, p_des: Any, q_guess: Any) -> tuple[np.ndarray, np.ndarray]:
        """Joint reference and shifted set-point ``(q_des, p_des + dp)`` for the force ``Fext`` (N).

        ``p_des`` is the nominal end-effector position (m, base frame),
        ``q_guess`` the IK's warm start (rad, e.g. the last q_des).
        """
        dp = self.updateDisplacement(Fext)
        target = np.asarray(p_des, dtype=float) + dp
        q_des, self.ik_success, self.out_of_workspace = self.ikin.endeffectorInverseKinematicsLineSearch(
            target, self.ee_frame, q_guess, False, False, postural_task=True, w_postural=self.w_postural,
            q_postural=self.q_postural)
        return q_des, target
