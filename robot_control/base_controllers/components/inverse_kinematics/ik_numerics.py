"""Numerics of the inverse kinematics: damping, step bounds, line search, the postural Hessian, joint wrapping.

Angles in rad, positions in m. ``J`` is a LOCAL_WORLD_ALIGNED frame Jacobian
(linear rows in m/rad first, then the angular rows: the joint axes of a chain
of revolute joints), ``e`` a task error.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from base_controllers.components.inverse_kinematics.ik_settings import IKSettings

__all__ = [
    "backtrack",
    "cap_step",
    "damping",
    "postural_lagrangian_hessian",
    "solve_eigen",
    "solve_floored",
    "symmetric_eigen",
    "wrap_to_limits",
]

_TWO_PI = 2.0 * math.pi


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


def cap_step(dq: np.ndarray, max_step: float) -> float:
    """Scale the joint step ``dq`` (rad) in place to a Euclidean norm of at most ``max_step``; return the factor."""
    norm2 = dq.dot(dq)
    if norm2 <= max_step * max_step:
        return 1.0
    scale = max_step / math.sqrt(norm2)
    dq *= scale
    return scale


def backtrack(
    merit_of_alpha: Callable[[float], float], merit0: float, slope: float, settings: IKSettings, first: float = 1.0
) -> float:
    """Armijo backtracking: the largest ``alpha = first beta^k`` (``beta = line_search_factor``,
    ``k < max_line_search_steps``) with ``merit(alpha) <= merit0 + armijo alpha slope``; 0.0 if none.

    ``slope`` is the directional derivative of the merit at ``alpha = 0`` (< 0 for a descent direction).
    """
    alpha = first
    for _ in range(settings.max_line_search_steps):
        if merit_of_alpha(alpha) <= merit0 + settings.armijo * alpha * slope:
            return alpha
        alpha *= settings.line_search_factor
    return 0.0


def postural_lagrangian_hessian(J6: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Hessian ``I + sum_i nu_i d2p_i/(dq_j dq_k)`` (n x n) of the postural task's Lagrangian.

    ``J6`` is the LOCAL_WORLD_ALIGNED frame Jacobian (6 x n) of a chain of
    revolute joints (linear rows ``Jlin`` first, joint axes ``a_k`` in the
    angular rows), ``nu`` the multiplier of the position constraint (rad^2/m).
    For revolute joints ``d2p/(dq_j dq_k) = a_j x Jlin_k`` for ``j <= k``
    (the joint nearer the base moves the other's lever arm), hence
    ``nu . (a_j x Jlin_k) = (nu x a_j) . Jlin_k = G[j, k]`` with
    ``G = (skew(nu) A)^T Jlin``: its upper triangle, mirrored.
    """
    G = pin.skew(nu).dot(J6[3:]).T.dot(J6[:3])
    G *= _half_upper(G.shape[0])
    H = G + G.T
    H.flat[:: H.shape[0] + 1] += 1.0
    return H


@lru_cache(maxsize=None)
def _half_upper(n: int) -> np.ndarray:
    """The n x n mask with ones above the diagonal and 0.5 on it: ``M + M.T`` of a masked ``M`` mirrors its upper
    triangle (``np.triu`` builds its mask anew each call, several times slower)."""
    return np.triu(np.ones((n, n))) - 0.5 * np.eye(n)


def solve_floored(M: np.ndarray, rhs: np.ndarray, floor: float) -> np.ndarray:
    """``M^-1 rhs`` for a symmetric ``M`` whose eigenvalues are first raised to at least ``floor`` (> 0).

    With ``M = V diag(w) V^T``: ``V diag(1 / max(w, floor)) V^T rhs``, a
    descent step of a possibly indefinite quadratic model. The eigensolver is
    LAPACK's ``dsyevd`` called directly (numpy's wrapper costs about 10 us on a
    3x3 matrix, LAPACK itself 3 us); ``np.linalg.eigh`` if LAPACK reports no
    convergence.
    """
    return solve_eigen(symmetric_eigen(M), rhs, floor)


def symmetric_eigen(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(w, V)`` with ``M = V diag(w) V^T`` for a symmetric ``M`` (LAPACK's ``dsyevd``, see :func:`solve_floored`)."""
    eigval, eigvec, info = lapack.dsyevd(M)
    if info != 0:
        eigval, eigvec = np.linalg.eigh(M)
    return eigval, eigvec


def solve_eigen(eigen: tuple[np.ndarray, np.ndarray], rhs: np.ndarray, floor: float) -> np.ndarray:
    """:func:`solve_floored` from the matrix's :func:`symmetric_eigen` ``(w, V)``: ``V diag(1 / max(w, floor)) V^T rhs``."""
    eigval, eigvec = eigen
    return eigvec.dot(eigvec.T.dot(rhs) / np.maximum(eigval, floor))


def wrap_to_limits(q: np.ndarray, q_guess: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, bool]:
    """Each angle shifted by k 2 pi to the value nearest ``q_guess`` within [lower, upper] (rad).

    Returns a new array and whether every joint found a value within its
    limits (a joint that cannot is clipped, from its value nearest the guess).
    """
    wrapped = q + _TWO_PI * np.round((q_guess - q) / _TWO_PI)
    if ((wrapped >= lower) & (wrapped <= upper)).all():
        return wrapped, True
    fixed = np.where(wrapped < lower, wrapped + _TWO_PI * np.ceil((lower - wrapped) / _TWO_PI), wrapped)
    fixed = np.where(fixed > upper, fixed - _TWO_PI * np.ceil((fixed - upper) / _TWO_PI), fixed)
    ok = (fixed >= lower) & (fixed <= upper)
    if ok.all():
        return fixed, True
    return np.where(ok, fixed, np.clip(wrapped, lower, upper)), False
