"""Cost of seeing the robot: the web viewer and the video recorder on exercise 2.3 over ROS (lockstep, max_rtf:=0).

Rows (``run(context) -> list[dict]``): each configuration runs right after a
run without it; ``ratio`` is the median of these pairs' ratios, ``ours`` and
``baseline`` the medians of the runs (the machine's load drifts between pairs):

* ``viewer_overhead``: control steps per wall second with ``viewer:=web``
  (``ours``) and without (``baseline``); no browser attached.
* ``viewer_overhead_browser``: the same with headless Chromium showing the
  page (software WebGL on the same machine: the worst case, a student's
  browser usually renders on its own GPU).
* ``console_overhead``: the same with the lab console open in headless
  Chromium (``/console/``: the 3D view and ``CONSOLE_FIELDS``, 6 fields of
  two 1 kHz topics and one 100 Hz topic, decimated to about 60 samples a
  second each) vs a run without the viewer. ``python bench/bench_viewer.py
  console`` measures this row alone.
* ``viewer_fps``: frames the viewer drew per wall second while the robot ran
  (the node's own count, windows in which states came faster than frames).
* ``video_overhead``: steps per wall second with ``video:=true`` vs without.
* ``video_frame_cost``: CPU time per 480x360 frame in the render process
  (``ours_us``) and the recorder's cost per step in the simulator's thread
  (``baseline_us``); the note gives what rendering inside the step would cost.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The headless browser and the ROS environment are the tests' tools.
sys.path.append(str(ROOT / "tests" / "tools"))
from ros_env import free_port, lab_launch, ros_env  # noqa: E402

DURATION = 10.0
#: Back-to-back pairs (baseline, viewer); the browser and video rows use REPEATS_OTHERS pairs.
REPEATS = 5
REPEATS_OTHERS = 3
#: A run that does not end in this time is stuck, s.
TIMEOUT = 300
FPS_LINE = re.compile(r"web viewer: \d+ frames \(\d+ redrawn.*?\), (\d+) frames per wall second")
CPU_LINE = re.compile(r"web viewer: .*CPU (\d+) % of a core")
VIDEO_LINE = re.compile(r"video: .* \((\d+) frames.*?([\d.]+) ms of CPU per frame.*?(\d+) dropped")
URL_LINE = re.compile(r"web viewer: (http://127\.0\.0\.1:\d+/static/)")
CONSOLE_LINE = re.compile(r"lab console: (http://127\.0\.0\.1:\d+/console/)")
#: What the console plots in ``console_overhead``: 6 fields, 3 charts.
CONSOLE_FIELDS = (
    "/ur5/contact_force/wrench/force/x:y:z /ur5/joint_states/position[0]:position[1] /ur5/wrench/wrench/force/z"
)


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def _launch(results: Path, extra: list[str]) -> subprocess.Popen:
    env = ros_env(free_port(), results / "ros_home")
    command = lab_launch("2.3", results, f"duration:={DURATION:g}", "max_rtf:=0", *extra)
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


class OutputReader:
    """Reads a process's output in a thread (a full pipe would stall the launch); ``wait_for`` a pattern."""

    def __init__(self, process: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(process,), daemon=True)
        self._thread.start()

    def _read(self, process: subprocess.Popen) -> None:
        assert process.stdout is not None
        for line in process.stdout:
            with self._changed:
                self.lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self.lines.append("")
            self._changed.notify_all()

    def wait_for(self, pattern: re.Pattern, timeout: float) -> re.Match | None:
        """The first match of ``pattern`` in the output, None if the output ends or ``timeout`` s pass."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                for line in self.lines:
                    match = pattern.search(line)
                    if match:
                        return match
                remaining = deadline - time.monotonic()
                if (self.lines and self.lines[-1] == "") or remaining <= 0.0:
                    return None
                self._changed.wait(remaining)

    def text(self) -> str:
        self._thread.join()
        return "".join(self.lines)


def _finish(process: subprocess.Popen, results: Path, reader: OutputReader) -> tuple[dict, str]:
    process.wait(timeout=TIMEOUT)
    output = reader.text()
    summary = results / "summary.json"
    if not summary.exists():
        raise RuntimeError(f"the lab wrote no summary (roslaunch exit {process.returncode}):\n{output[-3000:]}")
    return json.loads(summary.read_text()), output


def _run(results: Path, extra: list[str]) -> tuple[dict, str]:
    """One lab run; (summary, roslaunch output)."""
    process = _launch(results, extra)
    return _finish(process, results, OutputReader(process))


def _retried(run_once, results: Path, *args: object) -> tuple[dict, str]:
    """``run_once(results, *args)``, once more in a fresh folder if the lab wrote no summary (a shared machine)."""
    try:
        return run_once(results, *args)
    except RuntimeError:
        return run_once(results.with_name(results.name + "_retry"), *args)


def _run_with_browser(results: Path) -> tuple[dict, str]:
    """A lab run with the viewer and headless Chromium on the page for the whole run."""
    from headless_browser import HeadlessBrowser

    process = _launch(results, ["viewer:=web", "viewer_port:=0"])
    reader = OutputReader(process)
    match = reader.wait_for(URL_LINE, TIMEOUT)
    if match:
        with HeadlessBrowser() as browser:
            browser.goto(match.group(1))
            while process.poll() is None and not (results / "summary.json").exists():
                time.sleep(0.2)
    return _finish(process, results, reader)


def _run_with_console(results: Path) -> tuple[dict, str]:
    """A lab run with the viewer and headless Chromium on the console page, plotting ``CONSOLE_FIELDS``."""
    from headless_browser import HeadlessBrowser

    process = _launch(results, ["viewer:=web", "viewer_port:=0", f"plot:={CONSOLE_FIELDS}"])
    reader = OutputReader(process)
    match = reader.wait_for(CONSOLE_LINE, TIMEOUT)
    if match:
        with HeadlessBrowser(1280, 720) as browser:
            browser.goto(match.group(1))
            while process.poll() is None and not (results / "summary.json").exists():
                time.sleep(0.2)
    return _finish(process, results, reader)


def run_console(repeats: int = REPEATS_OTHERS) -> dict:
    """The ``console_overhead`` row: ``repeats`` back-to-back pairs (without the viewer, with the console)."""
    rates: list[float] = []
    base: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            baseline, _ = _retried(_run, Path(tmp) / f"base_console{i}", [])
            summary, _ = _retried(_run_with_console, Path(tmp) / f"console{i}")
            base.append(_steps_per_second(baseline))
            rates.append(_steps_per_second(summary))
    return {
        "name": "console_overhead",
        "ours": _median(rates),
        "baseline": _median(base),
        "ratio": _pair_ratio(rates, base),
        "p99_us": None,
        "n": len(rates),
        "note": "exercise 2.3, lockstep, max_rtf 0, headless Chromium on /console/ (3D view + 6 plotted fields) "
        "vs no viewer; ratio = median of back-to-back pairs; steps/s "
        f"{', '.join(f'{r:,.0f}' for r in rates)} vs {', '.join(f'{r:,.0f}' for r in base)} without",
    }


def _steps_per_second(summary: dict) -> float:
    return summary["ticks"] / summary["wall_time"]


def _inline_frame_ms() -> float:
    """CPU ms per 480x360 frame rendered in this process (what a render inside the step would cost)."""
    import numpy as np

    from base_controllers.utils.robot_model import urdf_path
    from ros_impedance_controller.sim_config import UR5_JOINT_NAMES
    from ros_impedance_controller.video_recorder import FrameRenderer

    renderer = FrameRenderer(urdf_path(), UR5_JOINT_NAMES, (0.5, 0.35, 1.75), "tavolo")
    q = np.array([0.5, -1.0, 1.0, -1.7, -1.7, 0.0])
    try:
        renderer.render(q)
        samples = []
        for k in range(20):
            started = time.process_time()
            renderer.render(q + 0.01 * k, sim_time=0.1 * k)
            samples.append(time.process_time() - started)
    finally:
        renderer.close()
    return 1e3 * _median(samples)


def _on_step_us() -> float:
    """Wall µs per ``VideoRecorder.on_step`` in the simulator's thread, over 100,000 steps (1 in 100 sends)."""
    from dataclasses import dataclass

    import numpy as np

    from base_controllers.utils.robot_model import urdf_path
    from ros_impedance_controller.sim_config import UR5_JOINT_NAMES
    from ros_impedance_controller.video_recorder import VideoOptions, VideoRecorder

    @dataclass
    class State:
        time: float
        q: np.ndarray

    with tempfile.TemporaryDirectory() as tmp:
        options = VideoOptions(enabled=True, size=(64, 48), results_dir=Path(tmp))
        recorder = VideoRecorder(options, urdf_path(), UR5_JOINT_NAMES, (0.5, 0.35, 1.75), None)
        states = [State(time=0.001 * (k + 1), q=np.zeros(6)) for k in range(100_000)]
        started = time.perf_counter()
        for state in states:
            recorder.on_step(state)
        elapsed = time.perf_counter() - started
        recorder.finish(timeout=120.0)
    return 1e6 * elapsed / len(states)


def _pair_ratio(ours: list[float], base: list[float]) -> float:
    """Median of the ratios of runs made back to back (the machine's load drifts between pairs)."""
    return _median([o / b for o, b in zip(ours, base)])


def run(context: dict | None = None) -> list[dict]:
    """The rows described in the module docstring."""
    kinds = {
        "viewer": ["viewer:=web", "viewer_port:=0"],
        "video": ["video:=true"],
        "browser": None,
    }
    rates: dict[str, list[float]] = {k: [] for k in kinds}
    baselines: dict[str, list[float]] = {k: [] for k in kinds}
    fps: list[float] = []
    frame_ms: list[float] = []
    dropped = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(REPEATS):
            for kind, extra in kinds.items():
                if kind != "viewer" and i >= REPEATS_OTHERS:
                    continue
                base, _ = _retried(_run, Path(tmp) / f"base_{kind}{i}", [])
                folder = Path(tmp) / f"{kind}{i}"
                if extra is None:
                    summary, output = _retried(_run_with_browser, folder)
                else:
                    summary, output = _retried(_run, folder, extra)
                baselines[kind].append(_steps_per_second(base))
                rates[kind].append(_steps_per_second(summary))
                fps += [float(m) for m in FPS_LINE.findall(output)] if kind == "viewer" else []
                for _, ms, lost in VIDEO_LINE.findall(output) if kind == "video" else []:
                    frame_ms.append(float(ms))
                    dropped += int(lost)
    all_base = [r for values in baselines.values() for r in values]

    def overhead(name: str, kind: str, note: str) -> dict:
        return {
            "name": name,
            "ours": _median(rates[kind]),
            "baseline": _median(baselines[kind]),
            "ratio": _pair_ratio(rates[kind], baselines[kind]),
            "p99_us": None,
            "n": len(rates[kind]),
            "note": f"{note}; ratio = median of back-to-back pairs; steps/s "
            f"{', '.join(f'{r:,.0f}' for r in rates[kind])} vs "
            f"{', '.join(f'{r:,.0f}' for r in baselines[kind])} without",
        }

    inline_ms = _inline_frame_ms()
    period_ms = 100.0 * 1e3 / _median(all_base)
    return [
        overhead("viewer_overhead", "viewer", "exercise 2.3, lockstep, max_rtf 0, viewer node + server, no browser"),
        overhead("viewer_overhead_browser", "browser", "as viewer_overhead with headless Chromium (SwiftShader) open"),
        run_console(),
        {
            "name": "viewer_fps",
            "ours": _median(fps) if fps else None,
            "baseline": 30.0,
            "ratio": _median(fps) / 30.0 if fps else None,
            "p99_us": None,
            "n": len(fps),
            "note": "frames per wall second while the robot ran (goal >= 30); viewer_rate 40 Hz",
        },
        overhead("video_overhead", "video", "video:=true, 480x360 at 10 frames per simulated s, render process"),
        {
            "name": "video_frame_cost",
            "ours_us": 1e3 * _median(frame_ms) if frame_ms else None,
            "baseline_us": _on_step_us(),
            "ratio": None,
            "p99_us": None,
            "n": len(frame_ms),
            "note": f"CPU per frame in the render process vs the recorder's cost per step in the simulator; "
            f"rendered inside the step a frame would cost {inline_ms:.0f} ms every 100 steps "
            f"({100 * inline_ms / period_ms:.0f} % of the loop at {_median(all_base):,.0f} steps/s); "
            f"{dropped} frames dropped",
        },
    ]


if __name__ == "__main__":
    import sys

    print(json.dumps([run_console()] if sys.argv[1:] == ["console"] else run(), indent=2))
