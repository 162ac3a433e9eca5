"""cpu:=auto: the claims, the busy sample, the watch on other work, and the placement of two real processes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from base_controllers.transports import cpu_pairing, ros_pair_placement
from base_controllers.transports.cpu_pairing import CpuClaim, CpuTimes, OtherWork

STAT = """cpu  300 0 100 600 0 0 0 0 0 0
cpu0 100 0 50 300 10 5 5 7 0 0
cpu1 200 0 50 300 0 0 0 0 0 0
intr 12345
"""


def _stat(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "stat"
    path.write_text(text)
    return path


def test_cpu_times_count_user_nice_system_irq_softirq_as_busy(tmp_path: Path) -> None:
    times = cpu_pairing.cpu_times(_stat(tmp_path, STAT))
    assert times == {0: CpuTimes(busy=160, total=477), 1: CpuTimes(busy=250, total=550)}


def test_busy_fractions_between_two_readings(tmp_path: Path) -> None:
    earlier = {0: CpuTimes(busy=100, total=1000), 1: CpuTimes(busy=100, total=1000)}
    later = {0: CpuTimes(busy=190, total=1100), 1: CpuTimes(busy=110, total=1100), 2: CpuTimes(busy=5, total=10)}
    assert cpu_pairing.busy_fractions(earlier, later) == pytest.approx({0: 0.9, 1: 0.1})
    assert CpuTimes(busy=5, total=10).busy_fraction_since(CpuTimes(busy=5, total=10)) == 0.0


def test_a_stat_file_without_cpu_lines_or_missing_is_a_placement_error(tmp_path: Path) -> None:
    with pytest.raises(cpu_pairing.PlacementError, match="has no per-CPU line"):
        cpu_pairing.cpu_times(_stat(tmp_path, "intr 1\n"))
    with pytest.raises(cpu_pairing.PlacementError, match="cannot read"):
        cpu_pairing.cpu_times(tmp_path / "absent")


def test_process_ticks_are_utime_plus_stime_after_a_name_with_spaces(tmp_path: Path) -> None:
    record = tmp_path / "42" / "stat"
    record.parent.mkdir()
    fields = ["S"] + [str(i) for i in range(4, 14)] + ["70", "30"] + ["0"] * 30
    record.write_text("42 (a name) with) spaces) " + " ".join(fields))
    assert cpu_pairing.process_ticks(42, proc=tmp_path) == 100
    with pytest.raises(cpu_pairing.PlacementError, match="cannot read"):
        cpu_pairing.process_ticks(43, proc=tmp_path)


def test_process_ticks_of_this_process_grow_with_its_work() -> None:
    before = cpu_pairing.process_ticks(os.getpid())
    end = time.process_time() + 0.1
    while time.process_time() < end:
        pass
    assert cpu_pairing.process_ticks(os.getpid()) - before >= 0.1 * os.sysconf("SC_CLK_TCK") - 2


def test_a_claimed_cpu_is_not_claimed_again_until_released(tmp_path: Path) -> None:
    first = CpuClaim.take(0, tmp_path)
    assert first is not None and first.held and first.cpu == 0
    assert CpuClaim.take(0, tmp_path) is None
    other = CpuClaim.take(1, tmp_path)
    assert other is not None
    first.release()
    first.release()  # idempotent
    assert not first.held
    again = CpuClaim.take(0, tmp_path)
    assert again is not None
    again.release()
    other.release()


def test_a_claim_held_by_another_process_ends_with_that_process(tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pathlib import Path\n"
            "from base_controllers.transports.cpu_pairing import CpuClaim\n"
            f"claim = CpuClaim.take(3, Path({str(tmp_path)!r})); print(claim is not None, flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "True"
        assert CpuClaim.take(3, tmp_path) is None
    finally:
        holder.kill()
        holder.wait()
    claim = CpuClaim.take(3, tmp_path)  # killed: the kernel dropped its lock
    assert claim is not None
    claim.release()


def test_the_least_busy_unclaimed_cpu_is_claimed_and_none_when_all_are_held(tmp_path: Path) -> None:
    busy = {0: 0.9, 1: 0.2, 2: 0.2, 3: 0.0}
    claims = [cpu_pairing.claim_least_busy(busy, {0, 1, 2}, tmp_path) for _ in range(3)]
    assert [claim.cpu for claim in claims if claim is not None] == [1, 2, 0]  # tie 1-2: the lower first
    assert cpu_pairing.claim_least_busy(busy, {0, 1, 2}, tmp_path) is None
    for claim in claims:
        assert claim is not None
        claim.release()
    claim = cpu_pairing.claim_least_busy({}, {5, 4}, tmp_path)
    assert claim is not None and claim.cpu == 4
    claim.release()


def test_other_work_is_the_cpu_busy_time_less_the_pair_time() -> None:
    watch = OtherWork(limit=0.25, windows=2)
    assert not watch.update(CpuTimes(busy=0, total=0), 0)  # the first reading only starts a window
    assert not watch.update(CpuTimes(busy=90, total=100), 80)  # 10 % by others
    assert watch.share == pytest.approx(0.10)
    assert not watch.update(CpuTimes(busy=190, total=200), 120)  # 60 %: once
    assert watch.share == pytest.approx(0.60)
    assert not watch.update(CpuTimes(busy=290, total=300), 210)  # 10 %: the count starts again
    assert not watch.update(CpuTimes(busy=390, total=400), 260)  # 50 %
    assert watch.update(CpuTimes(busy=490, total=500), 310)  # 50 %, twice running: leave
    assert not watch.update(CpuTimes(busy=490, total=500), 310)  # no time passed: no judgement


@pytest.mark.parametrize(("limit", "windows"), [(0.0, 2), (1.0, 2), (0.5, 0)])
def test_other_work_refuses_a_meaningless_limit(limit: float, windows: int) -> None:
    with pytest.raises(ValueError, match="limit must be in"):
        OtherWork(limit, windows)


def test_this_machine_is_recognised_by_its_names_and_addresses() -> None:
    assert cpu_pairing.is_this_machine("localhost")
    assert cpu_pairing.is_this_machine("127.0.0.1")
    assert cpu_pairing.is_this_machine(os.uname().nodename)
    assert not cpu_pairing.is_this_machine("192.0.2.1")  # TEST-NET-1: never a local address
    assert not cpu_pairing.is_this_machine("no-such-host.invalid")


@pytest.fixture
def sleeper() -> Iterator[int]:
    """A second process (the simulator's stand-in), with a thread of its own besides the main one."""
    process = subprocess.Popen(
        [sys.executable, "-c", "import threading, time; threading.Thread(target=time.sleep, args=(60,)).start()"]
    )
    yield process.pid
    process.kill()
    process.wait()


def _affinity_of_every_thread(pid: int) -> set[frozenset[int]]:
    return {frozenset(os.sched_getaffinity(int(tid))) for tid in os.listdir(f"/proc/{pid}/task")}


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two usable CPUs")
def test_place_sets_every_thread_of_a_process(sleeper: int) -> None:
    cpu = max(os.sched_getaffinity(0))
    time.sleep(0.2)  # the sleeper's second thread started
    cpu_pairing.place(sleeper, {cpu})
    assert _affinity_of_every_thread(sleeper) == {frozenset({cpu})}
    with pytest.raises(cpu_pairing.PlacementError, match="cannot list the threads of process"):
        cpu_pairing.place(2**22 + 1, {cpu})


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two usable CPUs")
def test_the_pair_placement_places_both_processes_and_puts_them_back(
    sleeper: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """In-process stand-in for the lab node (this test) and the simulator (the sleeper), without a ROS master."""
    usable = os.sched_getaffinity(0)
    monkeypatch.setattr(ros_pair_placement, "simulator_pid", lambda node: sleeper)
    monkeypatch.setattr(cpu_pairing.tempfile, "gettempdir", lambda: str(tmp_path))
    monkeypatch.setattr(ros_pair_placement, "START_SAMPLE", 0.05)
    busy_cpu = min(usable)
    held = CpuClaim.take(busy_cpu, tmp_path)  # another pair holds the first CPU
    placement = ros_pair_placement.PairPlacement("/ur5/ros_impedance_controller")
    placement.start()
    deadline = time.monotonic() + 60.0  # a hang, not load: placing takes milliseconds
    while placement.cpu is None and time.monotonic() < deadline:
        time.sleep(0.01)
    try:
        assert placement.cpu is not None and placement.cpu != busy_cpu
        assert _affinity_of_every_thread(sleeper) == {frozenset({placement.cpu})}
        assert _affinity_of_every_thread(os.getpid()) == {frozenset({placement.cpu})}
        assert CpuClaim.take(placement.cpu, tmp_path) is None  # claimed while placed
    finally:
        placement.stop(wait=60.0)  # the undo done before the checks below, however loaded the machine
        assert held is not None
        held.release()
    assert placement.cpu is None
    assert _affinity_of_every_thread(os.getpid()) == {frozenset(usable)}
    assert _affinity_of_every_thread(sleeper) == {frozenset(usable)}
    claim = CpuClaim.take(max(usable), tmp_path)  # given back
    assert claim is not None
    claim.release()
