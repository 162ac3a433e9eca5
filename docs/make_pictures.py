#!/usr/bin/env python3
"""Pictures and figures of README's "Exercises" section, from real runs of the lab.

    source setup.bash
    python docs/make_pictures.py                  # every exercise in process (no master), about 2 min
    python docs/make_pictures.py --only 2.3 2.5   # some of them (the others keep their figures)
    python docs/make_pictures.py --ros            # also: a ROS run of 2.3 with record:=true plotted from its
                                                  # bag by plot_topics, and rviz under Xvfb when it is installed

Each exercise runs through ``lab_exercises.L8_admittance.run_lab`` (the lab
node's code on the in-process transport, the same simulator core) with the
values of its README command. The exercise's most telling plot is copied to
``docs/L8_<exercise>.png``, its summary figures go to ``docs/exercises.json``,
and the generated blocks of README.md (between ``<!-- exercises:begin -->``
/ ``<!-- exercises:end -->`` and ``<!-- parameters:begin -->`` /
``<!-- parameters:end -->``) are rewritten from them and from ``L8_conf``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import string
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
README = ROOT / "README.md"
FIGURES = DOCS / "exercises.json"
LAB_LAUNCH = ROOT / "launch" / "L8_admittance.launch"
#: Size limits of the committed pictures, bytes.
MAX_PICTURE = 150_000
MAX_TOTAL = 2_000_000


# ---------------------------------------------------------------- exercises


@dataclass(frozen=True)
class Exercise:
    """One exercise of the README: its launch values, the plot shown, and what the student should see.

    ``text`` is that last part, a template of :data:`TEXT` filled in from the
    exercise's summary figures (:meth:`describe`).
    """

    name: str
    title: str
    values: dict[str, Any]
    plot: str
    text: str
    #: What the launch file chooses by itself for this exercise and run_lab does not (not shown in the command).
    launch_defaults: dict[str, Any] = field(default_factory=dict)

    @property
    def command(self) -> str:
        values = {"exercise": self.name, **self.values}
        args = " ".join(f"{key}:={_launch_value(value)}" for key, value in values.items())
        return f"roslaunch launch/L8_admittance.launch {args}"

    @property
    def picture(self) -> str:
        return f"L8_{self.name}.png"

    def describe(self, summary: dict) -> str:
        """The exercise's text with the figures of its run."""
        return TEXT.format(self.text, **summary, **_derived(summary))


def _launch_value(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "'[" + ",".join(f"{v:g}" for v in value) + "]'"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _mm(metres: float) -> str:
    """A length for the text: micrometres below 1 mm, else millimetres."""
    return f"{1e6 * metres:.2g} µm" if abs(metres) < 1e-3 else f"{1000.0 * metres:.1f} mm"


def _vector(values: list[float], unit: str, digits: int = 2) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + f") {unit}"


def _clean(values: list[float], digits: int) -> list[float]:
    return [0.0 if abs(v) < 0.5 * 10 ** -digits else v for v in values]


class _TextFormatter(string.Formatter):
    """``str.format`` with the units of the exercise texts as format specs (any other spec is Python's).

    ``{x:length}`` a length in µm or mm (:func:`_mm`); ``{x:m}`` a position
    vector in m to 1 mm; ``{x:mm}`` a displacement vector (m) written in mm
    to 0.1 mm; ``{x:N}`` a force vector in N to 0.1 N. The vectors write
    components under half their last digit as 0.
    """

    UNITS: ClassVar[dict[str, Callable[[Any], str]]] = {
        "length": _mm,
        "m": lambda metres: _vector(metres, "m", 3),
        "mm": lambda metres: _vector([1000 * v for v in _clean(metres, 4)], "mm", 1),
        "N": lambda force: _vector(_clean(force, 2), "N", 1),
    }

    def format_field(self, value: Any, format_spec: str) -> str:
        unit = self.UNITS.get(format_spec)
        return unit(value) if unit is not None else super().format_field(value, format_spec)


TEXT = _TextFormatter()


def _derived(summary: dict) -> dict[str, float]:
    """Figures the texts use that summary.json does not hold: the payload estimate's relative error."""
    if "payload_estimate" not in summary or "payload_mass" not in summary:
        return {}
    return {"payload_error": abs(summary["payload_estimate"] - summary["payload_mass"]) / summary["payload_mass"]}


EXERCISES: tuple[Exercise, ...] = (
    Exercise("1.1", "Homing in joint space", {"duration": 3.0}, "joint_position.png",
             "The arm starts at the simulator's q = [0, -0.8, 1, -1.8, -1.57, 0] and each joint is driven to "
             "q_0 = [0.5, -1, 1, -1.7, -1.7, 0] rad at `homing_velocity` (0.6 rad/s), then held: homing takes "
             "{exercise_start:.2f} s, and the largest joint error at the end is {final_joint_error:.1e} rad."),
    Exercise("1.2", "Sinusoidal joint reference", {"duration": 8.0}, "joint_position.png",
             "Every joint follows q_0 + 0.15 sin(2 pi 0.25 t) rad (`amplitude`, `frequency`) with its velocity "
             "set-point; in `joint_position.png` the actual and desired curves overlap: the largest joint "
             "tracking error at the end is {final_joint_error:.1e} rad."),
    Exercise("1.3", "Cartesian position (IK, 3D)", {"duration": 3.0}, "ee_position.png",
             "IK on the position of tool0 (3D, postural task towards q_0) for `ee_reference` = [-0.3, 0.5, -0.5] m "
             "(base frame). The joint reference jumps to the solution; the set-point limiter turns the jump into a "
             "motion each joint makes at no more than 80 % of its speed limit, with an acceleration the drives can "
             "give at the arm's state (so that they follow it): the shoulder pan turns 2.7 rad, the motion is over "
             "after about 1.4 s. tool0 ends {final_position_error:length} from the reference, at {final_position:m}."),
    Exercise("1.4", "Cartesian position and orientation (IK, 6D)", {"duration": 5.0}, "ee_orientation.png",
             "6D IK: the same position and the orientation `ee_orient_reference` = [-1.9, -0.5, -0.1] rad "
             "(roll-pitch-yaw), started from the 1.3 solution; the joints move there as in 1.3 (the pan 2.9 rad, "
             "the second wrist 2.2 rad), then hold. Started from q_0 itself the 6D IK flips the elbow, and that "
             "joint motion takes the tool through the table. `ee_orientation.png` shows the whole motion: final "
             "position error {final_position_error:length}, orientation error {final_orientation_error:.1e} rad."),
    Exercise("1.5", "Polynomial trajectory", {"duration": 10.0}, "ee_position.png",
             "A quintic polynomial (`poly_type`, `poly_duration` = 8 s) from FK(q_0) to `ee_reference`, solved by IK "
             "at every tick; `ee_position.png` shows the smooth S-shaped coordinates, and tool0 ends "
             "{final_position_error:length} from the reference. `poly_type:=cubic` for the cubic, "
             "`poly_orientation:=true` to also interpolate the orientation (slower: see the parameters)."),
    Exercise("2.3", "Admittance control, a push on the tool", {"duration": 11.0}, "admittance_tracking.png",
             "Admittance control (Kx = 1000 N/m, Dx = 300 N s/m) with a {push_force[2]:.0f} N push along world z "
             "on the tool from t = 5 s for 3 s: the reference moves by F/K = 3 cm. Over the last second of the push "
             "the contact force is {contact_force:N}, the admittance shift {admittance_shift:mm} and the tool "
             "deflection {deflection:mm}; 2 s after the push the tool is back within {return_error:length} of the "
             "nominal set-point (`admittance_tracking.png`)."),
    Exercise("2.4", "Admittance with a moving posture", {"duration": 11.0}, "admittance_tracking.png",
             "The same push while the postural reference follows the 1.2 sinusoid: the nominal tool position "
             "oscillates and the push adds its shift on top (mean shift over the last second of the push "
             "{admittance_shift:mm}, contact force {contact_force:N})."),
    Exercise("2.5", "Payload estimation", {"duration": 8.0}, "payload_estimate.png",
             "A {payload_mass:.1f} kg payload hangs at the tool (`payload_mass`, set in the simulator); the "
             "contact wrench estimated from the joint torques feeds a Kalman filter of the mass, which settles on "
             "{payload_estimate:.3f} kg ({payload_error:.1%} off) while the arm holds q_0 (largest joint error "
             "{final_joint_error:.1e} rad).",
             {"payload_mass": 1.5}),
    Exercise("3", "Potential-field planning around obstacles", {"duration": 30.0}, "tool_path_3d.png",
             "Potential fields in torque mode in the world `tavolo_obstacles` (a cube and a cylinder): attraction to "
             "`des_ee_goal` = [0.7, 1.1, 1.2] m (world) and repulsion of the five control points; tool0 ends "
             "{goal_error:length} from the goal after {sim_time:.0f} s, never closer than "
             "{min_obstacle_distance:length} to an obstacle (`tool_path_3d.png`, `obstacle_distances.png`).",
             {"control_type": "torque"}),
)

#: Figures of summary.json kept in docs/exercises.json.
KEPT = ("exercise", "control_type", "sim_time", "wall_time", "exercise_start", "final_joint_error",
        "final_position_error", "final_position", "final_orientation_error", "push_force", "contact_force",
        "admittance_shift", "deflection", "return_error", "payload_estimate", "payload_mass", "goal_error",
        "min_obstacle_distance", "ik_failures", "missed_ticks")


def run_exercise(exercise: Exercise, results: Path) -> dict:
    """Run one exercise in process; copy its plot into docs/; the kept summary figures."""
    from lab_exercises.L8_admittance import run_lab

    folder = results / exercise.name
    summary = run_lab({"exercise": exercise.name, "results_dir": str(folder), **exercise.launch_defaults,
                       **exercise.values})
    if summary.get("error"):
        raise RuntimeError(f"exercise {exercise.name} failed: {summary['error']}")
    with (folder / "summary.json").open() as stream:
        figures = {key: value for key, value in json.load(stream).items() if key in KEPT}
    shutil.copyfile(folder / exercise.plot, DOCS / exercise.picture)
    return figures


# ---------------------------------------------------------------- parameters

#: Unit and meaning of every L8_conf.lab_params key (checked against L8_conf: none missing, none extra).
PARAMETERS: dict[str, tuple[str, str]] = {
    "exercise": ("", "which exercise runs: 1.1, 1.2, 1.3, 1.4, 1.5, 2.3, 2.4, 2.5 or 3"),
    "duration": ("s", "simulated time of the exercise after homing (0: until Ctrl-C)"),
    "homing_velocity": ("rad/s", "joint speed of the homing to q_0 (1.1, and before every exercise)"),
    "amplitude": ("rad", "amplitude of the sinusoid q_0 + A sin(2 pi f t) on every joint (1.2, 2.4)"),
    "frequency": ("Hz", "frequency f of that sinusoid"),
    "ee_reference": ("m", "position reference of tool0, base frame (1.3-1.5)"),
    "ee_orient_reference": ("rad", "orientation reference of tool0, roll-pitch-yaw (1.4, 1.5)"),
    "poly_type": ("", "cubic or quintic polynomial from FK(q_0) to the reference (1.5)"),
    "poly_duration": ("s", "duration of that polynomial (1.5)"),
    "poly_orientation": ("", "1.5 also interpolates the orientation (6D IK); off: position only"),
    "Kx": ("N/m", "admittance stiffness (3x3; a scalar means that times identity) (2.3, 2.4)"),
    "Dx": ("N s/m", "admittance damping (3x3; a scalar means that times identity) (2.3, 2.4)"),
    "max_displacement": ("m", "bound on the norm of the admittance shift"),
    "push_force": ("N", "force applied on tool0, world frame (2.3, 2.4)"),
    "push_time": ("s", "when the push starts, after homing"),
    "push_duration": ("s", "how long the push lasts"),
    "payload_mass": ("kg", "mass the simulator attaches at the tool (default 1.5 for 2.5, else 0)"),
    "payload_process_noise": ("kg^2", "process noise variance of the payload Kalman filter (2.5)"),
    "payload_measurement_noise": ("kg^2", "measurement noise variance of the payload Kalman filter (2.5)"),
    "payload_settle_time": ("s", "payload estimation starts this long after homing (2.5)"),
    "des_ee_goal": ("m", "goal of tool0, world frame (3)"),
    "k_a": ("N/m", "attractive gain; beyond d_attr the attraction is conical with k_b = d_attr k_a (3)"),
    "d_attr": ("m", "switch distance between the quadratic and the conical attraction (3)"),
    "k_r": ("", "repulsive gain (Locosim's value) (3)"),
    "d_0": ("m", "influence distance of the obstacles (3)"),
    "planner_damping": ("N m s/rad", "joint damping B of the planner, per joint (3)"),
    "results_dir": ("", "results folder ('' = results/L8_<exercise> in the repository)"),
    "publish_decimation": ("ticks", "the lab's topics are published every this many control ticks (10 = 100 Hz)"),
}


def _default(value: Any) -> str:
    if isinstance(value, np.ndarray):
        if value.ndim == 2 and np.allclose(value, value[0, 0] * np.eye(value.shape[0])):
            return f"{value[0, 0]:g} I"
        return "[" + ", ".join(f"{v:g}" for v in value.ravel()) + "]"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    return f"'{value}'" if value == "" else str(value)


def parameter_table() -> str:
    """Markdown table of every L8_conf.lab_params key: name, default, unit, meaning."""
    from lab_exercises import L8_conf

    keys = list(L8_conf.lab_params)
    missing = [k for k in keys if k not in PARAMETERS]
    extra = [k for k in PARAMETERS if k not in L8_conf.lab_params]
    if missing or extra:
        raise KeyError(f"PARAMETERS out of date with L8_conf: missing {missing}, extra {extra}")
    rows = ["| name | default | unit | meaning |", "|---|---|---|---|"]
    for key in keys:
        unit, meaning = PARAMETERS[key]
        rows.append(f"| `{key}` | `{_default(L8_conf.lab_params[key])}` | {unit} | {meaning} |")
    return "\n".join(rows)


# ---------------------------------------------------------------- README blocks


def exercises_block(figures: dict[str, dict]) -> str:
    parts = []
    for exercise in EXERCISES:
        summary = figures.get(exercise.name)
        if summary is None:
            continue
        parts.append(
            f"### {exercise.name} {exercise.title}\n\n```bash\n{exercise.command}\n```\n\n"
            f"{exercise.describe(summary)}\n\n"
            f"![{exercise.name}: {exercise.plot}](docs/{exercise.picture})\n")
    return "\n".join(parts)


def replace_block(text: str, name: str, content: str) -> str:
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if begin not in text or end not in text:
        raise KeyError(f"README.md has no {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{content}\n{end}{tail}"


# ---------------------------------------------------------------- over ROS: plot_topics on a bag, rviz


def own_master_env(ros_home: Path | None = None) -> dict[str, str]:
    """This environment with a ROS master of its own, on a free loopback port (and ``ros_home`` as ROS_HOME)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}")
    if ros_home is not None:
        env["ROS_HOME"] = str(ros_home)
    return env


def start_xvfb() -> tuple[subprocess.Popen, str]:
    """A virtual X server on a display it picks itself (``-displayfd``): the process and ``:N``."""
    read_end, write_end = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write_end), "-screen", "0", "1280x800x24"],
                              pass_fds=(write_end,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_end)
    with os.fdopen(read_end) as stream:
        number = stream.readline().strip()
    if not number:
        server.kill()
        raise RuntimeError("Xvfb did not start")
    return server, f":{number}"


def ros_pictures(results: Path, with_rviz: bool) -> None:
    """A ROS run of 2.3 with record:=true: plot_topics on its bag; rviz under Xvfb when possible."""
    env = own_master_env()
    folder = results / "ros_2_3"
    xvfb = None
    args = ["roslaunch", str(LAB_LAUNCH), "exercise:=2.3", "duration:=9",
            "record:=true", f"results_dir:={folder}"]
    if with_rviz:
        xvfb, env["DISPLAY"] = start_xvfb()
        args.append("rviz:=true")
    lab = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        if with_rviz:
            # plot_topics returns after 6.5 s of simulated time: the push (5.9 s to 8.9 s) is on.
            subprocess.run(["rosrun", "robot_control", "plot_topics", "/ur5/contact_force/wrench/force/z",
                            "--duration", "6.5", "--wait", "120", "--output", str(results / "wait.png")],
                           env=env, check=True, capture_output=True, timeout=300)
            screenshot(env["DISPLAY"], DOCS / "rviz_2_3.png")
        lab.wait(timeout=300)
    finally:
        if lab.poll() is None:
            os.killpg(lab.pid, signal.SIGINT)
            lab.wait(timeout=60)
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(timeout=10)
    subprocess.run(["rosrun", "robot_control", "plot_topics", "--bag", str(folder / "L8.bag"),
                    "/ur5/contact_force/wrench/force/x:y:z", "/ur5/ee_pose/position/z,/ur5/ee_pose_des/position/z",
                    "--title", "plot_topics --bag L8.bag (exercise 2.3)",
                    "--output", str(DOCS / "plot_topics_2_3.png")],
                   check=True, env=env, timeout=120)


def screenshot(display: str, path: Path) -> None:
    """The screen of ``display`` as a small PNG: rviz's window, scaled to 960 px wide, 128 colours."""
    from PIL import ImageGrab

    image = ImageGrab.grab(xdisplay=display)
    box = image.getbbox()
    image = image.crop(box) if box else image
    image = image.resize((960, round(960 * image.height / image.width)))
    image.convert("P", palette=1, colors=128).save(path, optimize=True)


# ---------------------------------------------------------------- main


def check_sizes() -> None:
    """Every picture of this script under MAX_PICTURE bytes, all of them under MAX_TOTAL."""
    names = [e.picture for e in EXERCISES] + ["plot_topics_2_3.png", "rviz_2_3.png"]
    pictures = [DOCS / name for name in names if (DOCS / name).exists()]
    too_big = [f"{p.name} ({p.stat().st_size} B)" for p in pictures if p.stat().st_size > MAX_PICTURE]
    total = sum(p.stat().st_size for p in pictures)
    if too_big or total > MAX_TOTAL:
        raise RuntimeError(f"pictures too big: {', '.join(too_big) or 'none'}; total {total} B (max {MAX_TOTAL})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="EXERCISE", help="run only these exercises")
    parser.add_argument("--ros", action="store_true", help="also the ROS pictures (plot_topics on a bag, rviz)")
    parser.add_argument("--no-rviz", action="store_true", help="with --ros: skip the rviz screenshot")
    args = parser.parse_args(argv)
    selected = [e for e in EXERCISES if not args.only or e.name in args.only]
    unknown = set(args.only or ()) - {e.name for e in EXERCISES}
    if unknown:
        parser.error(f"unknown exercise(s): {', '.join(sorted(unknown))}")
    figures = json.loads(FIGURES.read_text()) if FIGURES.exists() else {}
    with tempfile.TemporaryDirectory(prefix="l8_pictures_") as tmp:
        results = Path(tmp)
        for exercise in selected:
            start = time.perf_counter()
            figures[exercise.name] = run_exercise(exercise, results)
            print(f"make_pictures: {exercise.name} in {time.perf_counter() - start:.1f} s -> docs/{exercise.picture}")
        if args.ros:
            with_rviz = not args.no_rviz and shutil.which("Xvfb") is not None
            ros_pictures(results, with_rviz)
            print("make_pictures: docs/plot_topics_2_3.png" + (", docs/rviz_2_3.png" if with_rviz else ""))
    FIGURES.write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n")
    text = replace_block(README.read_text(), "exercises", exercises_block(figures))
    README.write_text(replace_block(text, "parameters", parameter_table()))
    check_sizes()
    print(f"make_pictures: README.md blocks and {FIGURES.name} updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
