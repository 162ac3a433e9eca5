"""video:=true on a real lab run over ROS: the GIF in the results folder has a frame per 1/fps s and shows the arm move.

roslaunch (not rostest) runs the launch, so that the lab ending ends the
launch and the simulator node writes the GIF at its shutdown, as for a user.
The launch gets its own master on a free port.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageChops
from ros_env import free_port, lab_launch, ros_env  # tests/tools, on sys.path by tests/conftest.py

FPS = 10.0
#: A run that does not end in this time is stuck, s of wall time.
TIMEOUT = 600


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    results = tmp_path_factory.mktemp("video_run")
    env = ros_env(free_port(), results / "ros_home")
    command = lab_launch("2.3", results, "duration:=1.5", "video:=true", f"video_fps:={FPS:g}", "video_size:=240x180")
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=TIMEOUT, check=False)
    return results, done.stdout + done.stderr


def test_gif_has_one_frame_per_period_of_simulated_time(run: tuple[Path, str]) -> None:
    results, output = run
    gif = results / "video.gif"
    assert gif.exists(), output[-5000:]
    sim_time = json.loads((results / "summary.json").read_text())["sim_time"]
    with Image.open(gif) as video:
        frames = video.n_frames
        assert video.size == (240, 180)
        assert video.info["duration"] == pytest.approx(1000.0 / FPS)
    assert abs(frames - sim_time * FPS) <= 1.5, (frames, sim_time)
    assert "video: " in output and "0 dropped" in output, output[-3000:]


def test_gif_shows_the_arm_moving(run: tuple[Path, str]) -> None:
    results, _ = run
    with Image.open(results / "video.gif") as video:
        frames = []
        for index in (0, video.n_frames // 2):
            video.seek(index)
            frames.append(video.convert("RGB"))
    difference = np.asarray(ImageChops.difference(*frames)).max(axis=2)
    # The homing moves the arm: more than the time label (top-left corner) changes.
    label = np.zeros_like(difference, dtype=bool)
    label[:20, :90] = True
    assert np.count_nonzero((difference > 24) & ~label) > 0.01 * difference.size
