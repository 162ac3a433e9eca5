#!/usr/bin/env python3
"""Make the README's pictures: ``docs/viewer.png`` (the web viewer during exercise 3), ``docs/console_2_3.png``
(the lab console during the push of exercise 2.3) and ``docs/L8_2_3.gif``.

    source setup.bash && python docs/make_viewer_media.py            # all three
    source setup.bash && python docs/make_viewer_media.py console    # only the named ones (viewer, console, gif)

Each picture comes from a real run of the lab launch (own master on a free
port, headless): the screenshot by headless Chromium on the live page once
the tool has drawn a trail, the GIF by ``video:=true`` on exercise 2.3
(homing, then the 30 N push at 5 s). Paths and the master of its own are
``make_pictures``'s (this folder is on ``sys.path`` when the script runs).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from PIL import Image

from base_controllers.utils.headless_browser import HeadlessBrowser
from base_controllers.utils.web_viewer import scene_ready_expression
from make_pictures import DOCS, LAB_LAUNCH, ROOT, own_master_env

SCREENSHOT = DOCS / "viewer.png"
CONSOLE = DOCS / "console_2_3.png"
ANIMATION = DOCS / "L8_2_3.gif"
MAX_PNG_BYTES = 200_000
MAX_GIF_BYTES = 1_500_000
#: Trail points (one per 2 mm of tool motion) before the screenshot is taken.
TRAIL_POINTS = 120
TIMEOUT = 300.0


class MediaError(RuntimeError):
    """A picture could not be made."""


def _launch(results: Path, args: list[str]) -> tuple[subprocess.Popen, dict[str, str]]:
    """roslaunch of the lab with its own master on a free port, output into results/launch.log; (process, env)."""
    env = own_master_env(results / "ros_home")
    command = ["roslaunch", "--screen", str(LAB_LAUNCH), f"results_dir:={results}", *args]
    results.mkdir(parents=True, exist_ok=True)
    with (results / "launch.log").open("w") as log:
        process = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
    return process, env


def _viewer_url(process: subprocess.Popen, env: dict[str, str], log: Path) -> tuple[str, int]:
    """The viewer's URL (from the launch's log) and its mesh count (``/web_viewer/mesh_count``)."""
    marker = "web viewer: http://"
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline and process.poll() is None:
        for line in log.read_text().splitlines():
            if marker in line:
                url = "http://" + line.split(marker, 1)[1].split()[0]
                count = subprocess.run(["rosparam", "get", "/web_viewer/mesh_count"], env=env, capture_output=True,
                                       text=True, timeout=30, check=True).stdout
                return url, int(count)
        time.sleep(0.5)
    raise MediaError(f"the viewer did not start:\n{log.read_text()[-3000:]}")


def make_screenshot(tmp: Path) -> Path:
    """``docs/viewer.png``: exercise 3 (obstacles, goal, closest points, repulsive forces, trail)."""
    results = tmp / "ex3"
    process, env = _launch(results, ["exercise:=3", "duration:=25", "viewer:=web", "viewer_port:=0"])
    try:
        url, meshes = _viewer_url(process, env, results / "launch.log")
        trail = ("(() => { const n = viewer.scene_tree.find(['l8', 'trail', '<object>']).object;"
                 f" return n.geometry && n.geometry.attributes.position.count >= {2 * TRAIL_POINTS}; }})()")
        with HeadlessBrowser(800, 600) as browser:
            browser.goto(url)
            browser.wait_for(scene_ready_expression(meshes), TIMEOUT)
            browser.wait_for(trail, TIMEOUT)
            browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))")
            raw = browser.screenshot(tmp / "viewer_raw.png")
    finally:
        process.terminate()
        process.wait(timeout=60)
    return _save_png(raw, SCREENSHOT)


def _save_png(raw: Path, target: Path) -> Path:
    """``raw`` as an optimised RGB PNG at ``target`` (quantised to 256 colours when too large)."""
    with Image.open(raw) as image:
        image.convert("RGB").save(target, optimize=True)
        if target.stat().st_size > MAX_PNG_BYTES:
            image.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(target, optimize=True)
    if target.stat().st_size > MAX_PNG_BYTES:
        raise MediaError(f"{target.name} is {target.stat().st_size} bytes, more than {MAX_PNG_BYTES}")
    return target


def _in_scene_frame(expression: str) -> str:
    """A meshcat page expression (on ``viewer``) evaluated in the console's 3D view (its iframe)."""
    return f"(function (viewer) {{ return {expression}; }})(frames[0] && frames[0].viewer)"


def make_console_screenshot(tmp: Path) -> Path:
    """``docs/console_2_3.png``: the lab console during exercise 2.3's 30 N push (2 s into it, 1 s to go).

    At the wall clock's pace (``max_rtf:=1``) and with the push 10 s after the homing, so that the
    page (software WebGL) is up before the push and shows it while it lasts.
    """
    results = tmp / "console23"
    process, env = _launch(results, ["exercise:=2.3", "duration:=15", "push_time:=10", "max_rtf:=1",
                                     "viewer:=web", "viewer_port:=0"])
    force = "/ur5/contact_force/wrench/force/z"
    pushed_for = ("(() => { const s = window.l8console && l8console.state.series.get(" + repr(force) + ");"
                  " if (!s) return 0; const on = s.t.filter((t, k) => s.v[k] > 29);"
                  " return on.length && s.t[s.t.length - 1] - on[0] >= 2.0; })()")
    try:
        url, meshes = _viewer_url(process, env, results / "launch.log")
        with HeadlessBrowser(1280, 720) as browser:
            browser.goto(url.replace("/static/", "/console/"))
            browser.wait_for(_in_scene_frame(scene_ready_expression(meshes)), TIMEOUT)
            browser.wait_for(pushed_for, TIMEOUT)
            browser.evaluate("document.getElementById('pause-chart').click()")
            browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))")
            raw = browser.screenshot(tmp / "console_raw.png")
    finally:
        process.terminate()
        process.wait(timeout=60)
    return _save_png(raw, CONSOLE)


def make_animation(tmp: Path) -> Path:
    """``docs/L8_2_3.gif``: exercise 2.3 recorded by the simulator (``video:=true``)."""
    results = tmp / "ex23"
    process, _ = _launch(results, ["exercise:=2.3", "duration:=8", "video:=true", "video_size:=320x240"])
    process.wait(timeout=TIMEOUT)
    gif = results / "video.gif"
    if not gif.exists():
        raise MediaError(f"no GIF written:\n{(results / 'launch.log').read_text()[-3000:]}")
    shutil.copyfile(gif, ANIMATION)
    if ANIMATION.stat().st_size > MAX_GIF_BYTES:
        raise MediaError(f"{ANIMATION.name} is {ANIMATION.stat().st_size} bytes, more than {MAX_GIF_BYTES}")
    return ANIMATION


MAKERS = {"viewer": make_screenshot, "console": make_console_screenshot, "gif": make_animation}


def main(names: list[str]) -> int:
    unknown = sorted(set(names) - set(MAKERS))
    if unknown:
        print(f"make_viewer_media: unknown picture(s) {unknown}; choose among {sorted(MAKERS)}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="l8_media_") as folder:
        tmp = Path(folder)
        for name in names or list(MAKERS):
            made = MAKERS[name](tmp)
            print(f"{made.relative_to(ROOT)}: {made.stat().st_size:,} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
