"""A joint command (Locosim's ``/command``), its merge into the previous one, and its loss (no rospy).

``merge_command`` turns one JointState-like message into the command every
joint follows, all or nothing. ``CommandSource`` keeps the command the
simulator steps with: the last valid one, or, once valid commands stop for
longer than a timeout of wall time, a hold of the position measured at
that moment (the caller supplies it, gravity-compensated).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ImpedanceControllerError
from .finite import all_finite

#: The element types of the vectors ``_plain_command`` takes.
_FLOAT_ONLY = {float}


@dataclass(frozen=True)
class JointCommand:
    """References for every joint, in the simulator's joint order: rad, rad/s, N m."""

    q_des: np.ndarray
    qd_des: np.ndarray
    tau_ffwd: np.ndarray

    @classmethod
    def hold(cls, q: ArrayLike, tau_ffwd: ArrayLike | None = None) -> JointCommand:
        """Stay at ``q`` (rad) at rest, with feed-forward ``tau_ffwd`` (N m; default none)."""
        positions = np.array(q, dtype=float)
        tau = np.zeros_like(positions) if tau_ffwd is None else np.array(tau_ffwd, dtype=float)
        if tau.shape != positions.shape:
            raise ValueError(f"hold: {positions.size} positions but {tau.size} feed-forward torques")
        return cls(q_des=positions, qd_des=np.zeros_like(positions), tau_ffwd=tau)


class CommandError(ImpedanceControllerError, ValueError):
    """A command refused as a whole.

    ``reason`` names the kind of fault (one of ``REASONS``), ``field`` the
    message field at fault ("position", "velocity", "effort" or "name").
    """

    #: The kinds of malformed command.
    REASONS = ("non-finite value", "wrong length", "unknown joint", "repeated joint")

    def __init__(self, reason: str, field: str, message: str) -> None:
        if reason not in self.REASONS:
            raise ValueError(f"unknown command fault {reason!r}; known: {self.REASONS}")
        super().__init__(message)
        self.reason = reason
        self.field = field


def _field(label: str, values: Sequence[float], count: int, required: bool) -> list[float]:
    """One vector of a command as ``count`` finite floats; an empty optional field means zeros."""
    try:
        array = np.asarray(values, dtype=float).reshape(-1).tolist()
    except (TypeError, ValueError):
        raise CommandError("non-finite value", label, f"command: {label} must be numbers, got {values!r}") from None
    if not array and not required:
        return [0.0] * count
    if len(array) != count:
        raise CommandError("wrong length", label, f"command: {label} has {len(array)} values for {count} joints")
    if not all_finite(array):
        raise CommandError("non-finite value", label, f"command: {label} must be finite, got {array}")
    return array


def merge_command(
    previous: JointCommand,
    joint_names: Sequence[str],
    names: Sequence[str],
    position: Sequence[float],
    velocity: Sequence[float],
    effort: Sequence[float],
) -> JointCommand:
    """The command a JointState message asks for, starting from ``previous``.

    Without ``names`` the vectors are in ``joint_names`` order and
    ``position`` must cover every joint; with ``names`` only those joints
    change, matched by name (any order). An empty ``velocity`` or ``effort``
    means zeros for the joints addressed. Raises CommandError (naming the
    field or the joints) on unknown or repeated names, a length mismatch or
    a non-finite value; ``previous`` is then what still holds.
    """
    order = list(joint_names)
    addressed = list(names) if len(names) else order
    _check_names(addressed, order)
    return _merge_fields(previous, order, addressed, position, velocity, effort)


def _check_names(addressed: list[str], order: list[str]) -> None:
    """CommandError when ``addressed`` repeats a joint or names one that is not in ``order``."""
    if len(set(addressed)) != len(addressed):
        repeated = sorted({name for name in addressed if addressed.count(name) > 1})
        raise CommandError("repeated joint", "name", f"command: repeated joint name(s) {repeated} in {addressed}")
    unknown = [name for name in addressed if name not in order]
    if unknown:
        raise CommandError("unknown joint", "name", f"command: unknown joint(s) {unknown}; known: {order}")


def _merge_fields(
    previous: JointCommand,
    order: list[str],
    addressed: list[str],
    position: Sequence[float],
    velocity: Sequence[float],
    effort: Sequence[float],
) -> JointCommand:
    """``merge_command`` once the names are known to be valid: check the vectors, merge them."""
    count = len(addressed)
    if addressed == order:
        command = _plain_command(position, velocity, effort, count)
        if command is not None:
            return command
    q = _field("position", position, count, required=True)
    qd = _field("velocity", velocity, count, required=False)
    tau = _field("effort", effort, count, required=False)
    if addressed == order:
        return JointCommand(q_des=np.array(q), qd_des=np.array(qd), tau_ffwd=np.array(tau))
    indices = [order.index(name) for name in addressed]
    q_des, qd_des, tau_ffwd = previous.q_des.copy(), previous.qd_des.copy(), previous.tau_ffwd.copy()
    q_des[indices] = q
    qd_des[indices] = qd
    tau_ffwd[indices] = tau
    return JointCommand(q_des=q_des, qd_des=qd_des, tau_ffwd=tau_ffwd)


def _plain_command(
    position: Sequence[float], velocity: Sequence[float], effort: Sequence[float], count: int
) -> JointCommand | None:
    """The command when all three vectors are lists or tuples of ``count`` finite Python floats; else None.

    That is what a JointState message for every joint carries. One check of
    the eighteen numbers replaces three conversions by numpy (``_field``);
    for anything else the caller runs those, which accept or refuse it as
    they always did.
    """
    for vector in (position, velocity, effort):
        if not (type(vector) is tuple or type(vector) is list) or len(vector) != count:
            return None
    values = [*position, *velocity, *effort]
    # A sum of finite numbers is finite unless it overflows: then _field looks at each value.
    if set(map(type, values)) != _FLOAT_ONLY or not math.isfinite(sum(values)):
        return None
    return JointCommand(q_des=np.array(position), qd_des=np.array(velocity), tau_ffwd=np.array(effort))


class CommandSource:
    """The command to step with: the last valid one, or a hold once valid commands stop.

    Starts holding ``initial`` (nothing has arrived yet). ``accept`` merges a
    message and ends a hold. When commands were flowing and no valid one has
    arrived for more than ``timeout`` s of wall time (``clock``, s),
    ``lost`` turns true once: the caller then passes the hold command to
    ``hold``. Not thread-safe: the caller serialises the calls.
    """

    def __init__(
        self,
        joint_names: Sequence[str],
        initial: JointCommand,
        timeout: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f"command timeout must be a positive number of s, got {timeout!r}")
        self._names = tuple(joint_names)
        self._order = list(self._names)
        # A message that names every joint in this order, or none, needs no name check.
        self._order_is_distinct = len(set(self._order)) == len(self._order)
        self._command = initial
        self._timeout = float(timeout)
        self._clock = clock
        self._holding = True
        self._last_valid = clock()
        self._accepted = 0

    @property
    def command(self) -> JointCommand:
        """The command in force."""
        return self._command

    @property
    def holding(self) -> bool:
        """True while no command is in force (before the first one, and after a loss)."""
        return self._holding

    @property
    def accepted(self) -> int:
        """How many valid commands arrived so far."""
        return self._accepted

    @property
    def timeout(self) -> float:
        """Wall time without a valid command after which the arm is held, s."""
        return self._timeout

    def accept(
        self, names: Sequence[str], position: Sequence[float], velocity: Sequence[float], effort: Sequence[float]
    ) -> bool:
        """Merge one message into the command in force; True when it ends a hold.

        Raises CommandError (and nothing changes) on a malformed message.
        """
        if self._names_every_joint_in_order(names):
            command = _merge_fields(self._command, self._order, self._order, position, velocity, effort)
        else:
            command = merge_command(self._command, self._names, names, position, velocity, effort)
        self._command = command
        self._last_valid = self._clock()
        self._accepted += 1
        resumed, self._holding = self._holding, False
        return resumed

    def _names_every_joint_in_order(self, names: Sequence[str]) -> bool:
        """True when ``names`` is empty or is the joint order itself (a list, as rospy gives): no name to check."""
        return self._order_is_distinct and (not len(names) or (type(names) is list and names == self._order))

    def lost(self) -> bool:
        """True when commands were in force and none valid arrived for more than ``timeout`` s."""
        return not self._holding and self._clock() - self._last_valid > self._timeout

    def hold(self, command: JointCommand) -> None:
        """Step with ``command`` until the next valid message (after a loss)."""
        self._command = command
        self._holding = True

    def replace(self, command: JointCommand) -> None:
        """Step with ``command`` from now on, holding or not (the arm was teleported, the payload changed)."""
        self._command = command

    def restart(self) -> None:
        """Count the wall time without commands from now (after a pause, when no command could come)."""
        self._last_valid = self._clock()
