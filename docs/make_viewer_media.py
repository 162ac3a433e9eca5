#!/usr/bin/env python3
"""Make the README's pictures: ``docs/viewer.png`` (the web viewer during exercise 3) and ``docs/L8_2_3.gif``.

    source setup.bash && python docs/make_viewer_media.py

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
    with Image.open(raw) as image:
        image.convert("RGB").save(SCREENSHOT, optimize=True)
        if SCREENSHOT.stat().st_size > MAX_PNG_BYTES:
            image.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(SCREENSHOT, optimize=True)
    if SCREENSHOT.stat().st_size > MAX_PNG_BYTES:
        raise MediaError(f"{SCREENSHOT.name} is {SCREENSHOT.stat().st_size} bytes, more than {MAX_PNG_BYTES}")
    return SCREENSHOT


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


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="l8_media_") as folder:
        tmp = Path(folder)
        for made in (make_screenshot(tmp), make_animation(tmp)):
            print(f"{made.relative_to(ROOT)}: {made.stat().st_size:,} bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
