#!/usr/bin/env python3
"""The floor of the lab's transport: one lockstep tick's system calls alone, between two processes on one CPU.

``make bench``'s ``lab_cpu_split`` compares the lab node's transport (its
wait for a joint state and a wrench, its sending of /command) with the
controller's own code. This module measures what no Python transport of
that exchange can go under on the host of the run: the same three frames a
tick, the same sockets and the same placement, and nothing else.

- An *echo* process plays the simulator node: it waits for a command frame
  and answers with a wrench frame, then a joint-state frame (the
  simulator's order), each on a TCP
  connection of its own (loopback, TCP_NODELAY, as TCPROS connects). With
  ``step`` it steps a simulator core between the two (position mode, as
  exercise 2.3, holding q0), whose work leaves the pinger's caches as cold
  as the simulator node leaves the lab's.
- A *pinger* process plays the lab node's loop: one blocking ``recv_into``
  of the state (SO_RCVTIMEO, as ``DirectConnection`` reads), one of the
  wrench, one ``sendall`` of the command. No decoding, no encoding: the
  frames are bytes built once, of the lab's sizes (sensor_msgs/JointState
  of the six UR5 joints with their names, geometry_msgs/WrenchStamped).
- Both run on one CPU, as ``cpu:=auto`` places the pair: each hand-over is
  a context switch on that CPU.

``floor_us``: the pinger's thread CPU per round, the median of ``repeats``
blocks of ``rounds`` rounds. It holds the system calls, the switch back
from the echo process and the cold caches it leaves. The lab node's
``wait + send`` over the floor with ``step`` is how much of the transport is
Python.

Run alone: ``python3 bench/socket_floor.py`` prints the measurement as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ros_impedance_controller.direct_connection import POLL, timeval

#: Rounds before the first timed block (connections settled, caches warm).
WARMUP = 500
#: Timed blocks and rounds per block.
REPEATS = 7
ROUNDS = 2000
#: Longest wait (s) for the echo's connections and its first answers (its simulator loads first).
STARTUP_TIMEOUT = 30.0
_UINT32 = struct.Struct("<I")


def _frames() -> tuple[bytes, bytes, bytes]:
    """The state, wrench and command frames, as genpy serialises the lab's messages (values irrelevant).

    The state and the command are the same frame: a JointState of the six joints with their names.
    """
    from io import BytesIO

    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from ros_impedance_controller.sim_config import UR5_JOINT_NAMES

    def framed(message) -> bytes:
        buffer = BytesIO()
        message.serialize(buffer)
        body = buffer.getvalue()
        return _UINT32.pack(len(body)) + body

    six = [0.1] * len(UR5_JOINT_NAMES)
    joint_state = framed(JointState(name=list(UR5_JOINT_NAMES), position=six, velocity=six, effort=six))
    return joint_state, framed(WrenchStamped()), joint_state


def _place_on(cpu: int | None) -> None:
    """This process (one thread) on ``cpu`` only; None leaves it where the kernel puts it."""
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})


def _read_exactly(sock: socket.socket, chunk: memoryview, size: int) -> None:
    """Read ``size`` bytes into ``chunk``, one ``recv_into`` as a rule; ConnectionError if the peer left.

    A read that times out (SO_RCVTIMEO, the lab's ``POLL``) is tried again,
    as the lab's loop does: a slow echo is not a failure (``measure``'s
    timeout ends a stuck one).
    """
    got = 0
    while got < size:
        try:
            count = sock.recv_into(chunk[got:size] if got else chunk, size - got)
        except BlockingIOError:
            continue
        if not count:
            raise ConnectionError("the peer closed the connection")
        got += count


def _stepper() -> Callable[[], object]:
    """One step of a position-mode simulator core holding q0 (``bench_transport``'s, the node's defaults)."""
    import numpy as np
    from bench_transport import Q0, _core_simulator

    simulator = _core_simulator("position")
    q0, zeros = np.array(Q0), np.zeros(len(Q0))
    return lambda: simulator.step(q0, zeros, zeros)


def role_echo(port: int, cpu: int | None, step: bool) -> None:
    """The simulator's side: connect three times (state, wrench, command), answer each command until it leaves.

    With ``step``, a simulator step between a command and its answer.
    """
    _place_on(cpu)
    state, wrench, command = _frames()
    work = _stepper() if step else None
    connections = []
    for _ in range(3):
        sock = socket.create_connection(("127.0.0.1", port))
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        connections.append(sock)
    state_sock, wrench_sock, command_sock = connections
    chunk = memoryview(bytearray(len(command)))
    try:
        while True:
            _read_exactly(command_sock, chunk, len(command))
            if work is not None:
                work()
            wrench_sock.sendall(wrench)
            state_sock.sendall(state)
    except (ConnectionError, OSError):
        return


def role_pinger(cpu: int | None, rounds: int, repeats: int, step: bool) -> dict:
    """The lab's side: accept the echo's three connections, time ``repeats`` blocks of ``rounds`` rounds."""
    _place_on(cpu)
    state, wrench, command = _frames()
    listener = socket.create_server(("127.0.0.1", 0))
    echo = subprocess.Popen(
        [
            sys.executable,
            str(Path(__file__).resolve()),
            "--role",
            "echo",
            "--port",
            str(listener.getsockname()[1]),
            *_options(cpu, step),
        ],
        start_new_session=True,
    )
    try:
        listener.settimeout(STARTUP_TIMEOUT)
        state_sock, wrench_sock, command_sock = (listener.accept()[0] for _ in range(3))
        for sock in (state_sock, wrench_sock, command_sock):
            sock.settimeout(None)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, timeval(STARTUP_TIMEOUT))
        chunk = memoryview(bytearray(65536))

        def one_round() -> None:
            command_sock.sendall(command)
            _read_exactly(state_sock, chunk, len(state))
            _read_exactly(wrench_sock, chunk, len(wrench))

        for _ in range(WARMUP):  # the first answer waits for the echo's simulator to load
            one_round()
        state_sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, timeval(POLL))
        blocks = []
        for _ in range(repeats):
            start = time.thread_time_ns()
            for _ in range(rounds):
                one_round()
            blocks.append((time.thread_time_ns() - start) / rounds / 1e3)
    finally:
        listener.close()
        echo.kill()
        echo.wait()
    return {"floor_us": statistics.median(blocks), "blocks_us": blocks, "cpu": cpu, "rounds": rounds, "step": step}


@contextmanager
def _claimed_cpu() -> Iterator[int | None]:
    """A CPU as ``cpu:=auto`` picks one (the least busy no pair claims), claimed meanwhile; None if none is free."""
    from base_controllers.transports.cpu_pairing import busy_fractions, claim_least_busy, cpu_times

    before = cpu_times()
    time.sleep(0.2)
    claim = claim_least_busy(busy_fractions(before, cpu_times()), os.sched_getaffinity(0))
    try:
        yield None if claim is None else claim.cpu
    finally:
        if claim is not None:
            claim.release()


def _options(cpu: int | None, step: bool) -> list[str]:
    """The command-line options of a role for ``cpu`` and ``step``."""
    return [*(["--cpu", str(cpu)] if cpu is not None else []), *(["--step"] if step else [])]


def measure(rounds: int = ROUNDS, repeats: int = REPEATS, step: bool = True) -> dict:
    """The floor (module's text), in a fresh pinger process: ``floor_us``, its blocks and the CPU used."""
    with _claimed_cpu() as cpu:
        command = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--role",
            "pinger",
            "--rounds",
            str(rounds),
            "--repeats",
            str(repeats),
            *_options(cpu, step),
        ]
        result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"the socket floor's pinger failed (exit {result.returncode}):\n{result.stderr[-2000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--role", choices=("echo", "pinger"))
    parser.add_argument("--port", type=int)
    parser.add_argument("--cpu", type=int)
    parser.add_argument("--rounds", type=int, default=ROUNDS)
    parser.add_argument("--repeats", type=int, default=REPEATS)
    parser.add_argument("--step", action="store_true", help="a simulator step in the echo between command and answer")
    args = parser.parse_args()
    if args.role == "echo":
        role_echo(args.port, args.cpu, args.step)
    elif args.role == "pinger":
        print(json.dumps(role_pinger(args.cpu, args.rounds, args.repeats, args.step)))
    else:
        print(json.dumps(measure(args.rounds, args.repeats, args.step)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
