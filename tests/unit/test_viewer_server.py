"""The loopback meshcat server and the scene the web viewer puts in it (no ROS master, no browser).

The scene is read back the way a browser gets it: over the server's
websocket, as meshcat commands (msgpack).
"""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import tornado.websocket
import umsgpack

from base_controllers.params import base_offset
from base_controllers.utils import rviz_markers as rm
from base_controllers.utils.robot_model import getRobotModel
from ros_impedance_controller.world_description import load_world
from viewer.meshcat_server import LOOPBACK, ViewerServerError, check_port, start_server
from viewer.scene import CameraView
from viewer.web_viewer import ROBOT, ROOT, WebViewer

# The /proc/net/tcp reader is shared with the viewer's rostest node (tests/ros).
sys.path.append(str(Path(__file__).resolve().parents[1] / "ros"))
from net_tools import LOOPBACK_HEX, listening

Q_HOME = np.array([0.0, -0.8, 1.0, -1.8, -1.57, 0.0])
#: Wall time a quiet websocket means "the whole scene has arrived", s.
QUIET = 0.5


def scene_messages(port: int) -> list[dict]:
    """Every meshcat command a browser connecting now receives (until the socket is quiet)."""

    async def collect() -> list[dict]:
        ws = await tornado.websocket.websocket_connect(f"ws://{LOOPBACK}:{port}/")
        messages = []
        try:
            while True:
                data = await asyncio.wait_for(ws.read_message(), QUIET)
                if data is None:
                    break
                messages.append(umsgpack.unpackb(data))
        except asyncio.TimeoutError:
            pass
        finally:
            ws.close()
        return messages

    return asyncio.run(collect())


@pytest.fixture(scope="module")
def server():
    with start_server(0) as handle:
        yield handle


@pytest.fixture(scope="module")
def viewer(server):
    view = WebViewer(server.zmq_url, getRobotModel(), base_offset(), load_world("tavolo_obstacles"))
    view.show(Q_HOME)
    yield view
    view.close()


def test_server_listens_on_loopback_only(server) -> None:
    assert server.web_url == f"http://{LOOPBACK}:{server.port}/static/"
    for host, port in server.bound:
        assert host == LOOPBACK
        # Nothing on 0.0.0.0 or IPv6.
        assert listening(port) == [LOOPBACK_HEX], (port, listening(port))


def test_page_and_viewer_script_are_served_from_the_package(server) -> None:
    with urllib.request.urlopen(server.web_url, timeout=10) as page:
        html = page.read().decode()
    assert "MeshCat.Viewer" in html and "main.min.js" in html
    with urllib.request.urlopen(server.web_url + "main.min.js", timeout=10) as script:
        assert len(script.read()) > 100_000


def test_port_in_use_and_bad_ports_are_refused_clearly() -> None:
    with socket.socket() as taken:
        taken.bind((LOOPBACK, 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        with pytest.raises(ViewerServerError, match=f"{LOOPBACK}:{port} cannot start: port in use"):
            start_server(port)
    for bad in (-1, 65536, "seven", True, 1.5):
        with pytest.raises(ViewerServerError, match=r"viewer_port must be an integer in \[0, 65535\]"):
            check_port(bad)
    assert check_port("7000") == 7000


def test_server_stops_when_its_parent_exits() -> None:
    script = (
        "from viewer.meshcat_server import start_server\n"
        "s = start_server(0)\nprint(s.process.pid, s.port, flush=True)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True)
    pid, port = (int(v) for v in out.stdout.split())
    deadline = time.monotonic() + 60.0
    while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not Path(f"/proc/{pid}").exists(), "meshcat server outlived its parent"
    assert listening(port) == []


def test_scene_holds_robot_world_camera(server, viewer) -> None:
    messages = scene_messages(server.port)
    objects = {m["path"] for m in messages if m["type"] == "set_object"}
    robot = {p for p in objects if p.startswith(f"{ROOT}/{ROBOT}/")}
    assert len(robot) == viewer.mesh_count - 4  # four world objects: floor, table, cube, cylinder
    assert {f"{ROOT}/world/{name}" for name in ("floor", "table_top", "cube", "cylinder")} <= objects
    names = {g.name for g in getRobotModel().visual_model.geometryObjects}
    assert {p.split("/")[3] for p in robot} == names
    properties = {(m["path"], m["property"]): m["value"] for m in messages if m["type"] == "set_property"}
    assert properties[("/Cameras/default/rotated/<object>", "position")] == pytest.approx(
        CameraView().meshcat_position()
    )
    assert properties[("/Grid", "visible")] is False


def _transforms(messages: list[dict]) -> dict[str, np.ndarray]:
    return {m["path"]: np.array(m["matrix"]).reshape(4, 4).T for m in messages if m["type"] == "set_transform"}


def test_robot_placement_follows_the_joints_and_the_tool(server, viewer) -> None:
    robot = getRobotModel()
    q = Q_HOME + np.array([0.4, -0.2, 0.3, 0.1, 0.2, 0.3])
    viewer.show(q)
    placements = _transforms(scene_messages(server.port))
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    tool = base_offset() + data.oMf[robot.model.getFrameId("tool0")].translation
    np.testing.assert_allclose(viewer.tool_position(), tool, atol=1e-9)
    wrist = next(g for g in robot.visual_model.geometryObjects if g.name.startswith("wrist_3"))
    joint_frame = data.oMi[wrist.parentJoint] * wrist.placement
    matrix = placements[f"{ROOT}/{ROBOT}/{wrist.name}"]
    np.testing.assert_allclose(matrix[:3, 3], base_offset() + joint_frame.translation, atol=1e-6)
    viewer.show(Q_HOME)


def test_markers_and_trail_reach_the_scene(server, viewer) -> None:
    for x in np.linspace(0.0, 0.3, 5):
        viewer.show(Q_HOME + np.array([x, 0.0, 0.0, 0.0, 0.0, 0.0]))
    viewer.draw_trail()
    markers = [
        rm.sphere("target", 0, np.array([0.2, 0.9, 1.2]), 0.04, (0.1, 0.8, 0.1, 0.8)),
        rm.arrow("contact_force", 0, np.array([0.2, 0.9, 1.2]), np.array([0.0, 0.0, 0.3]), (0.9, 0.1, 0.1, 0.9)),
        rm.line_list("closest_points", 0, [(np.zeros(3), np.ones(3))], (1.0, 0.5, 0.0, 0.9)),
    ]
    assert viewer.set_markers(markers) == []
    deleted = rm.sphere("target", 1, np.zeros(3), 0.1, (1, 1, 1, 1))
    viewer.set_markers([rm.sphere("target", 1, np.zeros(3), 0.1, (1, 1, 1, 1))])
    deleted.action = 2
    viewer.set_markers([deleted])
    objects = {m["path"] for m in scene_messages(server.port) if m["type"] == "set_object"}
    assert {
        f"{ROOT}/markers/target/0/0",
        f"{ROOT}/markers/contact_force/0/0",
        f"{ROOT}/markers/contact_force/0/1",
        f"{ROOT}/markers/closest_points/0/0",
        f"{ROOT}/trail",
    } <= objects
    assert f"{ROOT}/markers/target/1/0" not in objects
