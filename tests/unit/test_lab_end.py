"""The end of a lab run: its exit status for ``make run``, its headline figures, its progress lines (no ROS)."""
from __future__ import annotations

import json
import math
from pathlib import Path

from base_controllers.utils.progress import ProgressReport, progress_line
from lab_exercises.L8_admittance import headline
from lab_exercises.L8_check_run import main, run_status


def _summary(**figures) -> dict:
    data = {"exercise": "2.3", "sim_time": 11.0, "wall_time": 5.5, "real_time_factor": 2.0, "ticks": 11000,
            "missed_ticks": 0, "error": None, "final_joint_error": 1e-6}
    data.update(figures)
    return data


def test_run_status_is_the_summarys_error(tmp_path: Path, capsys) -> None:
    assert run_status(tmp_path)[0] == 1 and "wrote no" in run_status(tmp_path)[1]
    (tmp_path / "summary.json").write_text("{half")
    assert run_status(tmp_path)[0] == 1
    (tmp_path / "summary.json").write_text(json.dumps(_summary(error="no joint state for 5.0 s")))
    assert main([str(tmp_path)]) == 1
    assert "the lab failed: no joint state for 5.0 s" in capsys.readouterr().err
    (tmp_path / "summary.json").write_text(json.dumps(_summary()))
    assert run_status(tmp_path) == (0, "")
    assert main([]) == 2


def test_headline_gives_the_pace_and_the_push_figures() -> None:
    lines = headline(_summary(contact_force=[0.0, 0.0, 30.0], admittance_shift=[0.0, 0.0, 0.03],
                              deflection=[0.0, 0.0, 0.0299], return_error=2.7e-7))
    assert lines[0] == "2.3: 11.00 s simulated in 5.5 s (2.00x real time), 11000 ticks, 0 missed"
    assert "contact force (0.0, 0.0, 30.0) N, admittance shift (0.0, 0.0, 30.0) mm, deflection (0.0, 0.0, 29.9) mm" in lines[1]
    assert lines[2] == "2.3: 2 s after the push the tool is 0.27 um from the set-point"
    failed = headline(_summary(error="the simulator refused the PD gains"))
    assert failed[-1] == "2.3: stopped: the simulator refused the PD gains"
    planner = headline(_summary(exercise="3", goal_error=0.0069, min_obstacle_distance=0.1534))
    assert planner[-1] == "3: tool0 6.9 mm from the goal, never closer than 153.4 mm to an obstacle"


def test_progress_line_every_period_of_wall_time_with_the_real_time_factor() -> None:
    now = [100.0]
    lines: list[str] = []
    report = ProgressReport(lines.append, period=5.0, clock=lambda: now[0])
    for tick in range(24001):
        now[0] = 100.0 + tick * 0.0005  # 2 ticks of 1 ms per ms of wall time
        report.update(1.0 + tick * 0.001, "2.3", 1.0, 11.0)
    assert lines == [progress_line(5.0 * k, "2.3", 11.0, 2.0) for k in (2, 4)]
    assert lines[0] == "2.3: t = 10.0 / 11.0 s simulated, 2.00x real time"
    assert progress_line(3.0, "2.3", 0.0, 1.5) == "2.3: t = 3.0 s simulated, 1.50x real time"
    assert progress_line(3.0, "2.3", math.inf, 1.5) == "2.3: t = 3.0 s simulated, 1.50x real time"
