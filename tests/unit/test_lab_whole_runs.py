"""Every exercise, in process, in both control modes where allowed: the whole run, not only its end.

Each case runs the lab node's code on the in-process transport and records
every state the simulator returns (independently of the lab's own log). On
the whole run, homing included:

* no joint ever turns faster than its URDF velocity limit;
* at most 1 % of the ticks have a joint at its effort limit (ticks while a
  push of more than 150 N acts, and for RECOVERY_TIME after it, are not
  counted: such a push overpowers the drives, which then bring the arm back);
* no tracking-error oscillation once the reference has settled (see
  :func:`oscillation`);
* ``joint_velocity.png`` plots the measured joint velocities.

Durations are shortened where the exercise allows it (the checks hold for
any duration: the motion of each exercise is in its first seconds). Each
case is its own test, so pytest-xdist can spread them over workers.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from base_controllers.utils.robot_model import getRobotModel
from lab_exercises import L8_plots
from lab_exercises.L8_admittance import SIMULATOR_START, LabAdmittanceController, load_parameters

#: Most ticks with a joint at its effort limit, as a share of the ticks counted.
SATURATED_SHARE = 0.01
#: Pushes above this force (N) overpower the drives: their ticks are not counted for saturation.
OVERPOWERING_PUSH = 150.0
#: Time (s) after an overpowering push whose ticks are not counted either (the drives bring the arm back).
RECOVERY_TIME = 0.2
#: A torque within this relative distance of the effort limit is "at the limit".
AT_LIMIT = 1e-6
#: The reference has settled from the first tick after which it stays this close (rad) to its final value.
SETTLED_REFERENCE = 1e-4
#: Tracking-error tolerance (rad) of the oscillation check: a rebound above the error's running minimum,
#: and the distance to the final error from SETTLING_TIME after the reference settled (0.5 mrad: 0.25 mm
#: at the tool 0.5 m away; Locosim's PD without the motion feed-forward rings with 10 to 20 mrad).
ERROR_TOLERANCE = 5e-4
#: Time (s) within which the error has decayed to its final value once the reference settled.
SETTLING_TIME = 1.0


@dataclass(frozen=True)
class Case:
    """One whole run: the exercise, its control type, the values changed from the README command."""

    exercise: str
    control_type: str
    values: dict[str, Any] = field(default_factory=dict)
    #: Whether the reference settles before the end (not for a sinusoid or the planner, which has none).
    settles: bool = True
    label: str = ""
    #: Tolerance (rad) of the oscillation check, ERROR_TOLERANCE unless the case says why not.
    error_tolerance: float | None = None

    @property
    def id(self) -> str:
        return f"{self.exercise}{self.label}-{self.control_type}"


def _both(exercise: str, values: dict[str, Any], settles: bool = True, label: str = "") -> list[Case]:
    return [Case(exercise, mode, values, settles, label) for mode in ("position", "torque")]


PUSH = {"push_time": 1.0, "push_duration": 1.0}
CASES: list[Case] = [
    *_both("1.1", {"duration": 1.5}),
    *_both("1.2", {"duration": 2.0}, settles=False),
    *_both("1.3", {"duration": 3.0}),
    *_both("1.4", {"duration": 3.0}),
    *_both("1.5", {"duration": 5.0, "poly_duration": 4.0}),
    *_both("1.5", {"duration": 4.0, "poly_duration": 3.0, "poly_orientation": True}, label="_orientation"),
    *_both("2.3", {"duration": 6.0, **PUSH}),
    *_both("2.4", {"duration": 3.0, **PUSH}, settles=False),
    Case("2.5", "position", {"duration": 3.0, "payload_mass": 1.5}),
    # The 1.5 kg payload is unknown to the controller (the exercise estimates it): Locosim's PD (damping ratio
    # about 0.3) rings on its weight and inertia when homing stops, 7 mrad at most, decaying within 1 s.
    Case("2.5", "torque", {"duration": 3.0, "payload_mass": 1.5}, error_tolerance=1e-2),
    # 500 N overpower the drives (the speed clamp holds the joints at their limits) and push the admittance
    # shift to max_displacement, from which it returns in seconds: speeds and efforts only.
    Case("2.3", "torque", {"duration": 4.0, **PUSH, "push_force": [0.0, 0.0, 500.0]}, settles=False, label="_500N"),
    Case("3", "torque", {"duration": 5.0}, settles=False),
]


@dataclass
class Run:
    """What one case leaves behind: the simulator's states, the lab's log and summary, the plotted velocities."""

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_des: np.ndarray
    log_qd: np.ndarray
    plotted_qd: np.ndarray
    summary: dict
    push: tuple[float, float, float]


def run_case(case: Case, folder, monkeypatch) -> Run:
    """Run ``case`` in process; record every simulator state and what joint_velocity.png is drawn from."""
    values = {"exercise": case.exercise, "control_type": case.control_type, "results_dir": str(folder), **case.values}
    lab, robot = load_parameters(values.get, set(values))
    options: dict[str, Any] = {"q_init": SIMULATOR_START.copy()}
    if lab["payload_mass"] > 0.0:
        options["payload_mass"] = lab["payload_mass"]
    controller = LabAdmittanceController(lab, robot, "in_process", options)
    controller.startSimulator("tavolo_obstacles" if case.exercise == "3" else "tavolo",
                              use_torque_control=case.control_type == "torque")
    controller.loadModelAndPublishers()
    simulator = controller.transport.simulator
    states, commands = [], []
    step = simulator.step

    def recording_step(q_des, qd_des, tau_ffwd):
        commands.append(np.array(q_des, dtype=float))
        state = step(q_des, qd_des, tau_ffwd)
        states.append(state)
        return state

    simulator.step = recording_step
    plotted: dict[str, np.ndarray] = {}
    plot_joint = L8_plots.plotJoint

    def recording_plot(title, t, actual, desired, names, unit, path, *args, **kwargs):
        if path.name == "joint_velocity.png":
            plotted["qd"] = np.array(actual)
        return plot_joint(title, t, actual, desired, names, unit, path, *args, **kwargs)

    monkeypatch.setattr(L8_plots, "plotJoint", recording_plot)
    try:
        summary = controller.run()
    finally:
        controller.deregister_node()
    push_start = summary["exercise_start"] + lab["push_time"]
    push = (float(np.linalg.norm(lab["push_force"])) if case.exercise in ("2.3", "2.4") else 0.0,
            push_start, push_start + lab["push_duration"])
    return Run(
        time=np.array([s.time for s in states]),
        q=np.array([s.q for s in states]),
        qd=np.array([s.qd for s in states]),
        tau=np.array([s.tau for s in states]),
        q_des=np.array(commands),
        log_qd=np.array(controller.log["qd"]),
        plotted_qd=plotted.get("qd", np.zeros((0, 6))),
        summary=summary,
        push=push,
    )


def saturated_ticks(run: Run, effort: np.ndarray) -> tuple[int, int]:
    """(ticks with a joint at its effort limit, ticks counted): ticks under an overpowering push are left out."""
    at_limit = np.any(np.abs(run.tau) >= effort * (1.0 - AT_LIMIT), axis=1)
    force, start, end = run.push
    counted = np.ones(len(run.time), dtype=bool)
    if force > OVERPOWERING_PUSH:
        counted &= ~((run.time >= start) & (run.time <= end + RECOVERY_TIME))
    return int(np.count_nonzero(at_limit & counted)), int(np.count_nonzero(counted))


def settle_index(q_des: np.ndarray) -> int:
    """First tick from which every joint's reference stays within SETTLED_REFERENCE of its final value."""
    away = np.any(np.abs(q_des - q_des[-1]) > SETTLED_REFERENCE, axis=1)
    moving = np.flatnonzero(away)
    return int(moving[-1]) + 1 if moving.size else 0


def oscillation(time: np.ndarray, error: np.ndarray) -> tuple[float, float]:
    """(largest rebound, largest late distance) of the tracking errors q_des - q (rad) of a settled reference.

    The errors ``error`` (ticks x joints) start when the reference has
    settled; d_j(t) = |e_j(t) - e_j(end)| is each joint's distance to its
    final error (a static error, e.g. an uncompensated payload's sag, may
    remain). The error "decays monotonically within SETTLING_TIME" when, on
    every joint, d_j never rises more than ERROR_TOLERANCE above its running
    minimum (the rebound of an oscillation that crosses and comes back) and,
    from SETTLING_TIME on, d_j stays within ERROR_TOLERANCE.
    """
    distance = np.abs(error - error[-1])
    rebound = float(np.max(distance - np.minimum.accumulate(distance, axis=0)))
    late = time >= time[0] + SETTLING_TIME
    return rebound, float(np.max(distance[late])) if np.any(late) else 0.0


def test_oscillation_measure_tells_a_ringing_error_from_a_decaying_one() -> None:
    """The check itself: a damped oscillation (zeta 0.3) fails it, an overdamped decay passes."""
    t = np.arange(0.0, 3.0, 0.001)
    ringing = 0.05 * np.exp(-0.3 * 9.0 * t) * np.cos(9.0 * np.sqrt(1 - 0.09) * t)
    decaying = 0.03 * np.exp(-8.0 * t) + 0.02 * np.exp(-30.0 * t) + 1e-3  # to a static error of 1 mrad
    rebound, _ = oscillation(t, ringing[:, None])
    assert rebound > 10 * ERROR_TOLERANCE
    assert max(oscillation(t, decaying[:, None])) <= ERROR_TOLERANCE
    slow = 0.05 * np.exp(-1.0 * t)
    assert oscillation(t, slow[:, None])[1] > ERROR_TOLERANCE


@pytest.fixture(scope="module")
def limits() -> tuple[np.ndarray, np.ndarray]:
    model = getRobotModel("ur5").model
    return np.asarray(model.velocityLimit, dtype=float), np.asarray(model.effortLimit, dtype=float)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_whole_run_stays_within_the_drives(case: Case, limits, tmp_path, monkeypatch) -> None:
    speed_limits, effort = limits
    run = run_case(case, tmp_path, monkeypatch)
    assert run.summary["error"] is None and run.summary["missed_ticks"] == 0
    assert np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.qd)) and np.all(np.isfinite(run.tau))

    peak = np.max(np.abs(run.qd), axis=0)
    assert np.all(peak <= speed_limits), f"peak joint speeds {peak.round(3).tolist()} rad/s, limits {speed_limits}"

    saturated, counted = saturated_ticks(run, effort)
    assert saturated <= SATURATED_SHARE * counted, f"{saturated} of {counted} ticks at an effort limit"

    if case.settles:
        start = settle_index(run.q_des)
        assert run.time[-1] - run.time[start] > SETTLING_TIME, "the reference did not settle in time to check"
        rebound, late = oscillation(run.time[start:], run.q_des[start:] - run.q[start:])
        tolerance = case.error_tolerance or ERROR_TOLERANCE
        assert rebound <= tolerance, f"the tracking error rebounds by {rebound:.2e} rad after the reference settled"
        assert late <= tolerance, f"the tracking error is still {late:.2e} rad from its final value 1 s later"

    # The lab's log and the plot hold the simulator's measured velocities, every tick from the first state on.
    np.testing.assert_array_equal(run.log_qd[1:], run.qd[: len(run.log_qd) - 1])
    np.testing.assert_array_equal(run.plotted_qd, run.log_qd)
