"""The transport's fast path against its plain path: the same /command, bit for bit, over a whole run.

Exercise 2.3 (homing, the admittance, a push and its release) runs twice over
ROS, with ``fast_path:=true`` (wire-format messages, direct reads, /command
without joint names) and ``fast_path:=false`` (genpy and rospy's threads),
against ``lockstep_start_sim.py``: a lockstep simulator that starts when the
controller is connected, so both runs start from the same state. Every
command the simulator receives must be the same in both runs: stamps,
positions, velocities and efforts, bit for bit.
"""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

from lab_tools import HERE, LAB_LAUNCH, WAIT, Process, free_port, read_summary, ros_env, roslaunch

JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
RUN = {
    "exercise": "2.3",
    "sim": "false",
    "duration": "1.5",
    "push_time": "0.3",
    "push_duration": "0.6",
    "push_force": "[12, -8, 20]",
    "control_type": "position",
}


def _run(tmp: Path, fast_path: bool) -> tuple[dict, dict]:
    name = "fast" if fast_path else "plain"
    port = free_port()
    env = ros_env(port, tmp / f"ros_home_{name}")
    results = tmp / name
    lab = roslaunch(
        LAB_LAUNCH,
        {**RUN, "fast_path": str(fast_path).lower(), "results_dir": results},
        env,
        tmp / f"lab_{name}.log",
        port=port,
    )
    sim = Process(
        [sys.executable, str(HERE / "lockstep_start_sim.py"), str(tmp / f"{name}.json")], env, tmp / f"sim_{name}.log"
    )
    try:
        assert lab.wait(4 * WAIT) == 0, lab.output()[-5000:]
    finally:
        sim.stop()
        lab.stop()
    assert sim.popen.returncode == 0, sim.output()[-5000:]
    for topic in ("/ur5/joint_states", "/ur5/wrench"):
        assert (f"{topic}: read by the control loop" in lab.output()) == fast_path, lab.output()[-5000:]
    return json.loads((tmp / f"{name}.json").read_text()), read_summary(results)


def _bits(values: list[float]) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def test_the_fast_path_sends_the_plain_paths_commands_bit_for_bit(tmp_path: Path) -> None:
    fast, fast_summary = _run(tmp_path, fast_path=True)
    plain, plain_summary = _run(tmp_path, fast_path=False)
    for summary in (fast_summary, plain_summary):
        assert summary["missed_ticks"] == 0 and summary["error"] is None, summary
    assert fast["pushes"] == plain["pushes"] and len(fast["pushes"]) == 1
    assert len(fast["commands"]) == len(plain["commands"]) > 2000
    for k, (ours, theirs) in enumerate(zip(fast["commands"], plain["commands"])):
        assert ours[:2] == theirs[:2], f"command {k}: stamp {ours[:2]} != {theirs[:2]}"
        for field in (3, 4, 5):
            assert _bits(ours[field]) == _bits(theirs[field]), f"command {k}, field {field}: {ours} != {theirs}"
    # The simulator's order is the controller's: the fast path leaves the names out (/command's names are optional).
    assert {tuple(c[2]) for c in fast["commands"]} == {()}
    assert {tuple(c[2]) for c in plain["commands"]} == {tuple(JOINTS)}
