#!/usr/bin/env python3
"""Transport bound of a lockstep exchange over ROS, and the simulator's rates (lockstep and core alone).

Rows (``run() -> list[dict]``; ``__main__`` prints them as JSON):

- ``transport_bound``: bare rospy ping-pong between two processes, one
  sensor_msgs/JointState each way (six joints, names, position, velocity,
  effort), each side answering from its subscriber callback.
  ``ours`` = round trips per second, ``p99_us`` = 99th percentile of one
  round trip. No exchange over ROS between two Python nodes can go faster:
  it is the bound of any lockstep loop.
- ``sim_lockstep_rate``: the simulator node (``ros_impedance_controller``,
  lockstep, headless, ``max_rtf`` 0, world tavolo) with a trivial
  controller that answers each joint state with a command holding q0 with
  the gravity feed-forward g(q) (Pinocchio). ``ours`` = steps per second,
  ``baseline`` = the ping-pong rate, ``ratio`` = ours / baseline.
- ``sim_core_rate``: ``PyBulletSimulator.step`` alone, in process, with the
  node's defaults (torque mode, tavolo, default sub-steps) holding q0 with
  g(q0): ``ours`` = steps per second, ``ours_us`` = time of one step.
  ``position_us``: the same step in position mode (exercise 2.3's, the
  drives' velocity servo), timed in blocks alternating with the torque
  mode's; ``position_ratio`` = the median of the blocks' ratios.

Every figure is the median over ``REPEATS`` repetitions of ``EXCHANGES``
exchanges (or steps). The ROS rows run on a master of their own, on a free
port, and every process started here is stopped at the end. Nothing fails
on a time: the goals are printed next to the figures by ``run_bench.py``.
Both ends of the ROS exchanges use the transport settings of the simulator
node (TCP_NODELAY, publishers without a queue thread), so that the ratio
compares like with like.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ros_impedance_controller.sim_config import UR5_JOINT_NAMES

if TYPE_CHECKING:
    from ros_impedance_controller.simulator_core import PyBulletSimulator

ROOT = Path(__file__).resolve().parents[1]
# A master port and ROS_HOME of its own: the tests' tool.
sys.path.append(str(ROOT / "tests" / "tools"))
from ros_env import free_port, ros_env  # noqa: E402

Q0 = [0.5, -1.0, 1.0, -1.7, -1.7, 0.0]
#: Repetitions and exchanges (or steps) per repetition.
REPEATS = 5
EXCHANGES = 2000
#: Exchanges before the first timed repetition (connections settled, caches warm).
WARMUP = 300
#: Wall time allowed for a process to come up or a measurement to finish, s.
STARTUP_TIMEOUT = 60.0
MEASURE_TIMEOUT = 300.0


# ---------------------------------------------------------------- helpers


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


def _percentile_us(samples_ns: list[int], percentile: float) -> float:
    return float(np.percentile(np.asarray(samples_ns, dtype=float), percentile) / 1e3)


def _stop(process: subprocess.Popen) -> None:
    """SIGINT the process group started for ``process``, then SIGKILL it if it lingers."""
    if process.poll() is not None:
        return
    for sig, wait in ((signal.SIGINT, 15.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


@contextmanager
def _ros_master() -> Iterator[dict[str, str]]:
    """A roscore on a free port, logs in a temporary ROS_HOME; yields the environment that points at it."""
    port = free_port()
    with tempfile.TemporaryDirectory(prefix="bench_transport_") as home:
        env = ros_env(port, Path(home))
        master = subprocess.Popen(
            ["roscore", "-p", str(port)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            _wait_for_master(env["ROS_MASTER_URI"], master)
            yield env
        finally:
            _stop(master)


def _wait_for_master(uri: str, master: subprocess.Popen) -> None:
    import rosgraph

    deadline = time.monotonic() + STARTUP_TIMEOUT
    while time.monotonic() < deadline:
        if master.poll() is not None:
            raise RuntimeError(f"roscore exited with code {master.returncode}")
        if rosgraph.Master("/bench_transport", master_uri=uri).is_online():
            return
        time.sleep(0.1)
    raise RuntimeError(f"no ROS master at {uri} after {STARTUP_TIMEOUT} s")


# ---------------------------------------------------------------- roles (separate processes)


def _joint_state():
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = list(UR5_JOINT_NAMES)
    msg.position = list(Q0)
    msg.velocity = [0.0] * 6
    msg.effort = [0.0] * 6
    return msg


def _publisher(topic: str, message_class: type, queued: bool):
    """The simulator node's kind of publisher (no queue thread, Nagle off), or rospy's queued one."""
    import warnings

    import rospy

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SyntaxWarning)
        return rospy.Publisher(topic, message_class, tcp_nodelay=True, queue_size=1 if queued else None)


def _wait_connections(*endpoints, timeout: float = STARTUP_TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while any(e.get_num_connections() == 0 for e in endpoints):
        if time.monotonic() > deadline:
            raise RuntimeError("peers did not connect")
        time.sleep(0.02)


class _Exchange:
    """One side of a measured exchange, answering from a subscriber callback.

    ``answer`` (called in the subscriber thread with each message) sends the
    next message while a measurement runs; between measurements the side
    stays silent. ``measure`` lets ``WARMUP`` answers go, then times the
    next ``EXCHANGES`` without breaking the chain. ``last_message`` is the
    newest message received, answered or not.
    """

    def __init__(self, answer) -> None:
        self._answer = answer
        self.last_message = None
        self._active = False
        self._count = 0
        self._last_ns = 0
        self._start_ns = 0
        self._end_ns = 0
        self._cpu = (0.0, 0.0)
        self._samples_ns: list[int] = []
        self._done = threading.Event()

    def on_message(self, message) -> None:
        self.last_message = message
        if not self._active:
            return
        now = time.perf_counter_ns()
        self._count += 1
        if self._count == WARMUP:
            self._start_ns = now
            self._cpu = (time.process_time(), 0.0)
        elif self._count > WARMUP:
            self._samples_ns.append(now - self._last_ns)
        if self._count == WARMUP + EXCHANGES:
            self._end_ns = now
            self._cpu = (self._cpu[0], time.process_time())
            self._active = False
            self._done.set()
            return
        self._last_ns = time.perf_counter_ns()
        self._answer(message)

    def measure(self, kick) -> dict:
        """One repetition; ``kick`` starts the exchange when the peer is silent."""
        self._done.clear()
        self._count, self._samples_ns = 0, []
        self._active = True
        kick()
        if not self._done.wait(MEASURE_TIMEOUT):
            raise RuntimeError(f"only {self._count} of {WARMUP + EXCHANGES} exchanges within {MEASURE_TIMEOUT} s")
        seconds = (self._end_ns - self._start_ns) / 1e9
        return {
            "rate": EXCHANGES / seconds,
            "p50_us": _percentile_us(self._samples_ns, 50),
            "p99_us": _percentile_us(self._samples_ns, 99),
            "cpu_us": (self._cpu[1] - self._cpu[0]) / EXCHANGES * 1e6,
        }


def _serve(exchange: _Exchange, kick) -> None:
    """Print "ready", then one JSON line per "measure" read on stdin, until "quit" or end of input."""
    import rospy

    print("ready", flush=True)
    for line in sys.stdin:
        if line.strip() != "measure":
            break
        print(json.dumps(exchange.measure(kick)), flush=True)
    rospy.signal_shutdown("done")


def _topic(kind: str, queued: bool) -> str:
    return f"/bench_{kind}" + ("_queued" if queued else "")


def role_echo(queued: bool) -> None:
    """Answer each ping with a JointState on the pong topic."""
    import rospy
    from sensor_msgs.msg import JointState

    rospy.init_node(_topic("echo", queued).lstrip("/"), disable_signals=True)
    answer = _joint_state()
    pub = _publisher(_topic("pong", queued), JointState, queued)

    def on_ping(msg: JointState) -> None:
        answer.position = msg.position
        pub.publish(answer)

    rospy.Subscriber(_topic("ping", queued), JointState, on_ping, queue_size=1, tcp_nodelay=True)
    rospy.spin()


def role_pinger(queued: bool) -> None:
    """Ping-pong with ``role_echo``: a round trip per answer."""
    import rospy
    from sensor_msgs.msg import JointState

    rospy.init_node(_topic("pinger", queued).lstrip("/"), disable_signals=True)
    ping = _joint_state()
    pub = _publisher(_topic("ping", queued), JointState, queued)
    exchange = _Exchange(lambda _msg: pub.publish(ping))
    sub = rospy.Subscriber(_topic("pong", queued), JointState, exchange.on_message, queue_size=1, tcp_nodelay=True)
    _wait_connections(pub, sub)
    time.sleep(0.3)
    _serve(exchange, lambda: pub.publish(ping))


def role_sim_client(robot: str) -> None:
    """A trivial controller of the simulator node: each joint state is answered by a hold of q0 with g(q)."""
    import pinocchio as pin
    import rospy
    from sensor_msgs.msg import JointState

    from base_controllers.utils.robot_model import getRobotModel

    model = getRobotModel(robot)
    rospy.init_node("bench_sim_client", disable_signals=True)
    command = _joint_state()
    pub = _publisher("/command", JointState, queued=False)

    def answer(msg: JointState) -> None:
        g = pin.computeGeneralizedGravity(model.model, model.data, np.asarray(msg.position))
        command.effort = g.tolist()
        pub.publish(command)

    exchange = _Exchange(answer)
    sub = rospy.Subscriber(f"/{robot}/joint_states", JointState, exchange.on_message, queue_size=1, tcp_nodelay=True)
    _wait_connections(pub, sub)
    command.effort = pin.computeGeneralizedGravity(model.model, model.data, np.asarray(Q0)).tolist()
    # Lockstep: between measurements the simulator waits for this connected client's next command
    # (however long); each measurement starts with one, a hold of q0 with g(q0).
    _serve(exchange, lambda: pub.publish(command))


# ---------------------------------------------------------------- orchestration


class _Role:
    """A role process driven line by line over its stdin/stdout."""

    def __init__(self, env: dict[str, str], role: str, *args: str) -> None:
        self.name = role
        self.process = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--role", role, *args],
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
        )

    def _line(self) -> str:
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"bench role {self.name} exited (code {self.process.poll()})")
        return line.strip()

    def wait_ready(self) -> None:
        while self._line() != "ready":
            continue

    def measure(self) -> dict:
        self.process.stdin.write("measure\n")
        self.process.stdin.flush()
        return json.loads(self._line())

    def stop(self) -> None:
        if self.process.poll() is None:
            try:
                self.process.stdin.write("quit\n")
                self.process.stdin.flush()
                self.process.wait(timeout=10)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                pass
        _stop(self.process)


@contextmanager
def ping_pong() -> Iterator[Callable[[], float]]:
    """``transport_bound``'s lean ping-pong, kept up: yields a function that times one repetition (round trips/s).

    For benches that pair the bound with measurements of their own, taken
    right before or after it (the host's speed drifts within a minute).
    """
    with _ros_master() as env:
        roles = [_Role(env, "echo")]
        try:
            pinger = _Role(env, "pinger")
            roles.append(pinger)
            pinger.wait_ready()
            yield lambda: pinger.measure()["rate"]
        finally:
            for role in reversed(roles):
                role.stop()


def _cpu_seconds(pid: int) -> float:
    """CPU time (user + system) of process ``pid`` so far, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _simulator_pid(launch: subprocess.Popen) -> int | None:
    """The simulator node started by ``launch`` (a child of roslaunch), if /proc shows it."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            command = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError):
            continue
        if parent == launch.pid and b"ros_impedance_controller_node" in command:
            return int(stat.parent.name)
    return None


def _launch_simulator(env: dict[str, str], extra: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [
            "roslaunch",
            str(ROOT / "launch" / "ros_impedance_controller_ur5.launch"),
            "max_rtf:=0",
            "world:=tavolo",
            f"q_init:={Q0}",
            *extra,
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def ros_rows(extra: list[str] | None = None) -> list[dict]:
    """transport_bound and sim_lockstep_rate, measured in alternation (the machine's load drifts)."""
    with _ros_master() as env:
        processes: list = []
        try:
            processes += [_Role(env, "echo"), _Role(env, "echo", "--queued")]
            pinger = _Role(env, "pinger")
            processes.append(pinger)
            pinger.wait_ready()
            queued_pinger = _Role(env, "pinger", "--queued")
            processes.append(queued_pinger)
            queued_pinger.wait_ready()
            launch = _launch_simulator(env, extra or [])
            processes.append(launch)
            client = _Role(env, "sim-client", "ur5")
            processes.append(client)
            client.wait_ready()
            simulator = _simulator_pid(launch)
            bound, queued, sim = [], [], []
            for _ in range(REPEATS):
                bound.append(pinger.measure())
                before = _cpu_seconds(simulator) if simulator else math.nan
                sim.append(client.measure())
                after = _cpu_seconds(simulator) if simulator else math.nan
                sim[-1]["node_cpu_us"] = (after - before) / (WARMUP + EXCHANGES) * 1e6
                queued.append(queued_pinger.measure())
        finally:
            for process in reversed(processes):
                process.stop() if isinstance(process, _Role) else _stop(process)
    return [_bound_row(bound, queued), _lockstep_row(sim, _median([r["rate"] for r in bound]), extra or [])]


def _bound_row(bound: list[dict], queued: list[dict]) -> dict:
    return {
        "name": "transport_bound",
        "ours": _median([r["rate"] for r in bound]),
        "n": REPEATS * EXCHANGES,
        "p99_us": _median([r["p99_us"] for r in bound]),
        "queued_rate": _median([r["rate"] for r in queued]),
        "note": f"rospy ping-pong, one JointState each way, 2 processes, publishers without queue thread, TCP_NODELAY: "
        f"round trips/s, median of {REPEATS} x {EXCHANGES}; median round trip {_median([r['p50_us'] for r in bound]):.0f} us, "
        f"CPU {_median([r['cpu_us'] for r in bound]):.0f} us per round trip on the pinging side; "
        f"with rospy's queued publishers (queue_size=1): {_median([r['rate'] for r in queued]):,.0f}/s",
    }


def _lockstep_row(sim: list[dict], bound: float, extra: list[str]) -> dict:
    rate = _median([r["rate"] for r in sim])
    return {
        "name": "sim_lockstep_rate",
        "ours": rate,
        "baseline": bound,
        "ratio": rate / bound,
        "n": REPEATS * EXCHANGES,
        "p99_us": _median([r["p99_us"] for r in sim]),
        "note": f"simulator node, lockstep, headless, max_rtf 0, tavolo, controller holding q0 with g(q): steps/s, "
        f"median of {REPEATS} x {EXCHANGES}, alternating with the ping-pong; median step period "
        f"{_median([r['p50_us'] for r in sim]):.0f} us; CPU per step: node {_median([r['node_cpu_us'] for r in sim]):.0f} us, "
        f"controller {_median([r['cpu_us'] for r in sim]):.0f} us" + (f"; {' '.join(extra)}" if extra else ""),
    }


def _core_simulator(control_type: str) -> PyBulletSimulator:
    """A simulator core with the node's defaults in ``control_type`` mode, at q0."""
    import base_controllers.params as conf
    from base_controllers.utils.robot_model import urdf_path
    from ros_impedance_controller.simulator_core import PyBulletSimulator, SimConfig

    config = SimConfig(
        urdf_path=urdf_path(),
        q_init=np.array(Q0),
        spawn=tuple(conf.base_offset()),
        world="tavolo",
        control_type=control_type,
    )
    return PyBulletSimulator(config)


def _time_steps(sim: PyBulletSimulator, command: tuple[np.ndarray, np.ndarray, np.ndarray], steps: int) -> float:
    """Seconds (wall) of one ``sim.step(*command)``, the mean of ``steps``."""
    start = time.perf_counter()
    for _ in range(steps):
        sim.step(*command)
    return (time.perf_counter() - start) / steps


def sim_core_row() -> dict:
    """``PyBulletSimulator.step`` alone with the node's defaults, holding q0 with g(q0); and in position mode.

    The two modes run in alternating blocks of ``EXCHANGES`` steps, so that
    their ratio is taken at the same moment of the host.
    """
    import pybullet as pb

    with _core_simulator("torque") as torque, _core_simulator("position") as position:
        tau = pb.calculateInverseDynamics(torque.robot_id, Q0, [0.0] * 6, [0.0] * 6, physicsClientId=torque.client)
        command = (np.array(Q0), np.zeros(6), np.array(tau))
        per_step: dict[str, list[float]] = {"torque": [], "position": []}
        for sim in (torque, position):
            _time_steps(sim, command, WARMUP)
        for _ in range(REPEATS):
            per_step["torque"].append(_time_steps(torque, command, EXCHANGES))
            per_step["position"].append(_time_steps(position, command, EXCHANGES))
        substeps = torque.config.substeps
    seconds, position_seconds = _median(per_step["torque"]), _median(per_step["position"])
    position_ratio = _median([p / t for p, t in zip(per_step["position"], per_step["torque"])])
    return {
        "name": "sim_core_rate",
        "ours": 1.0 / seconds,
        "ours_us": seconds * 1e6,
        "n": REPEATS * EXCHANGES,
        "position_us": position_seconds * 1e6,
        "position_ratio": position_ratio,
        "note": f"PyBulletSimulator.step alone (torque mode, tavolo, {substeps} sub-step(s) per 1 ms): steps/s, "
        f"median of {REPEATS} x {EXCHANGES}; in position mode (exercise 2.3's: the drives' velocity servo, "
        f"alternating blocks) {position_seconds * 1e6:.1f} us a step, {position_ratio:.2f}x",
    }


def _with_load(rows: list[dict]) -> list[dict]:
    """Each note ends with the 1-minute load average at the end (the machine may be shared)."""
    load = os.getloadavg()[0]
    return [{**row, "note": f"{row['note']}; load average {load:.1f}"} for row in rows]


def run() -> list[dict]:
    """The three rows: transport_bound, sim_lockstep_rate, sim_core_rate."""
    return _with_load(ros_rows() + [sim_core_row()])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--role", choices=("echo", "pinger", "sim-client"), help=argparse.SUPPRESS)
    parser.add_argument("--queued", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("robot", nargs="?", default="ur5", help=argparse.SUPPRESS)
    parser.add_argument(
        "--sim-arg",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="extra argument of the simulator's launch file (sim_lockstep_rate only)",
    )
    args = parser.parse_args()
    if args.role == "echo":
        role_echo(args.queued)
    elif args.role == "pinger":
        role_pinger(args.queued)
    elif args.role == "sim-client":
        role_sim_client(args.robot)
    else:
        rows = _with_load(ros_rows(args.sim_arg) + [sim_core_row()])
        print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
