"""The lab console without ROS: presets, decimation, control requests, origin checks, and its web server.

The server is the loopback meshcat server with ``console=True``; the viewer
node's side of its ZeroMQ link is played here by a PAIR socket.
"""
from __future__ import annotations

import asyncio
import json
import threading
import urllib.error
import urllib.request

import numpy as np
import pytest
import tornado.httpclient
import tornado.websocket
import zmq

from base_controllers.utils.console import (
    DEFAULT_PLOTS,
    BurstPacer,
    MAX_PUSH_FORCE,
    ControlError,
    ControlRequest,
    Decimator,
    OriginError,
    SampleBuffer,
    check_same_origin,
    default_plot,
    split_plot_text,
)
from base_controllers.utils.meshcat_server import LOOPBACK, start_server
from base_controllers.utils.topic_plot import SpecSyntaxError, parse_arguments


def test_presets_are_valid_plot_topics_arguments_and_the_launch_value_wins() -> None:
    for exercise, text in DEFAULT_PLOTS.items():
        groups = parse_arguments(split_plot_text(text))
        assert all(path.startswith("/ur5/") for group in groups for path in group), exercise
    assert parse_arguments(split_plot_text(DEFAULT_PLOTS["2.3"])) == [
        ["/ur5/contact_force/wrench/force/z"], ["/ur5/ee_pose/position/z", "/ur5/ee_pose_des/position/z"]]
    assert default_plot("2.3", " /a/x ") == "/a/x"
    assert default_plot("2.5") == DEFAULT_PLOTS["2.5"]
    with pytest.raises(SpecSyntaxError, match="no field given"):
        split_plot_text("   ")
    with pytest.raises(SpecSyntaxError, match="quotation"):
        split_plot_text("'/a/x")


def test_decimation_keeps_60_samples_per_second_of_a_1khz_topic_and_restarts_when_time_goes_back() -> None:
    decimator = Decimator(60.0)
    times = np.arange(0, 10000) * 1e-3
    kept = np.array([t for t in times if decimator.keep(t)])
    # One sample in 17 at 1 kHz: the first that is 1/60 s after the last kept.
    assert len(kept) == pytest.approx(10 * 1000 / 17, abs=2)
    assert np.min(np.diff(kept)) >= 1 / 60 - 1e-12
    assert np.max(np.diff(kept)) <= 1 / 60 + 1e-3 + 1e-12
    assert decimator.keep(0.5), "a time before the last kept one restarts the decimation"
    with pytest.raises(ValueError):
        Decimator(0.0)


def test_burst_pacer_sleeps_once_per_burst_of_back_to_back_messages() -> None:
    now = [0.0]
    sleeps: list[float] = []

    def sleep(seconds: float) -> None:
        sleeps.append(seconds)
        now[0] += seconds

    pacer = BurstPacer(0.008, burst_gap=1e-4, sleep=sleep, clock=lambda: now[0])
    pacer.pace()
    for _ in range(8):
        now[0] += 2e-5
        pacer.pace()
    assert sleeps == [0.008], "the burst that piled up during the hold goes through without a sleep"
    now[0] += 1e-3
    pacer.pace()
    assert sleeps == [0.008, 0.008], "the next lone message holds the thread again"


def test_sample_buffer_hands_each_sample_out_once_with_nan_as_null() -> None:
    buffer = SampleBuffer(["/a/x", "/a/y"], rate=10.0)
    for t in np.arange(0, 1, 0.01):
        if buffer.wants(t):
            buffer.add(t, (t, float("nan")))
    taken = buffer.take()
    assert len(taken["/a/x"][0]) == 10
    assert taken["/a/x"][1] == pytest.approx(taken["/a/x"][0])
    assert taken["/a/y"][1] == [None] * 10
    assert buffer.take() == {}


def test_control_requests_are_checked_before_anything_moves() -> None:
    push = ControlRequest.parse({"action": "push", "force": [0, 0, 20], "duration": 1})
    assert (push.force, push.duration) == ((0.0, 0.0, 20.0), 1.0)
    assert ControlRequest.parse({"action": "payload", "mass": 1.5}).mass == 1.5
    assert ControlRequest.parse({"action": "home"}).action == "home"
    bad = [
        ({"action": "launch"}, "unknown control"),
        ({"action": "push", "force": [0, 20], "duration": 1}, "3 numbers"),
        ({"action": "push", "force": [0, 0, "x"], "duration": 1}, "must be a number"),
        ({"action": "push", "force": [0, 0, None], "duration": 1}, "must be a number"),
        ({"action": "push", "force": [0, 0, 2 * MAX_PUSH_FORCE], "duration": 1}, "stronger than"),
        ({"action": "push", "force": [0, 0, 20], "duration": 0}, "duration must be in"),
        ({"action": "push", "force": [0, 0, 20], "duration": float("inf")}, "finite"),
        ({"action": "payload", "mass": -1}, "payload mass must be in"),
        ({"action": "payload", "mass": True}, "must be a number"),
    ]
    for body, message in bad:
        with pytest.raises(ControlError, match=message):
            ControlRequest.parse(body)


def test_only_the_console_page_itself_passes_the_origin_check() -> None:
    check_same_origin("127.0.0.1:7000", "http://127.0.0.1:7000")
    check_same_origin("localhost:8000", "http://localhost:8000")
    check_same_origin("[::1]:7000", "http://[::1]:7000")
    refused = [
        ("127.0.0.1:7000", "http://evil.example", "another origin"),
        ("127.0.0.1:7000", "http://127.0.0.1:7001", "another origin"),
        ("127.0.0.1:7000", "null", "another origin"),
        ("127.0.0.1:7000", None, "no Origin"),
        ("evil.example:7000", "http://evil.example:7000", "not this machine's loopback"),
        ("192.0.2.10:7000", "http://192.0.2.10:7000", "not this machine's loopback"),
        (None, "http://127.0.0.1:7000", "no Host"),
    ]
    for host, origin, message in refused:
        with pytest.raises(OriginError, match=message):
            check_same_origin(host, origin)


# ---------------------------------------------------------------- the web server


class FakeNode:
    """The viewer node's end of the console link: answers every request, records them."""

    def __init__(self, url: str) -> None:
        self.socket = zmq.Context.instance().socket(zmq.PAIR)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(url)
        self.requests: list[dict] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            if self.socket.poll(50):
                request = json.loads(self.socket.recv())
                self.requests.append(request)
                self.socket.send(json.dumps({"reply": request["id"], "ok": True, "message": "done"}).encode())

    def broadcast(self, payload: dict) -> None:
        self.socket.send(json.dumps({"broadcast": payload}).encode())

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.socket.close()


@pytest.fixture(scope="module")
def console():
    with start_server(0, console=True) as server:
        node = FakeNode(server.console_url)
        try:
            yield server, node
        finally:
            node.close()


def _post(url: str, body: object, headers: dict[str, str]) -> tuple[int, dict]:
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, method="POST", headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=20) as answer:
            return answer.status, json.loads(answer.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def test_console_server_serves_page_and_plotly_locally_on_loopback(console) -> None:
    server, _ = console
    assert server.console_page == f"http://{LOOPBACK}:{server.port}/console/"
    assert all(host == LOOPBACK for host, _ in server.bound)
    assert len(server.bound) == 3, "web, meshcat's ZeroMQ and the console link"
    with urllib.request.urlopen(server.console_page, timeout=10) as page:
        html = page.read().decode()
    assert 'src="lib/plotly.min.js"' in html and 'src="/static/"' in html
    assert "http" not in html.replace('src="/static/"', ""), "the page loads nothing from elsewhere"
    with urllib.request.urlopen(server.console_page + "lib/plotly.min.js", timeout=10) as script:
        assert b"plotly.js" in script.read(2000)


def test_console_api_relays_same_origin_requests_and_refuses_others(console) -> None:
    server, node = console
    own = f"{LOOPBACK}:{server.port}"
    api = f"http://{own}/console/api/"
    json_type = {"Content-Type": "application/json"}
    status, answer = _post(api + "control", {"action": "push", "force": [0, 0, 20], "duration": 1},
                           {**json_type, "Origin": f"http://{own}"})
    assert (status, answer["ok"], answer["message"]) == (200, True, "done")
    assert node.requests[-1]["control"] == {"action": "push", "force": [0.0, 0.0, 20.0], "duration": 1.0, "mass": 0.0}
    status, answer = _post(api + "plot", {"fields": "/a/x"}, {**json_type, "Origin": f"http://{own}"})
    assert status == 200 and node.requests[-1]["fields"] == "/a/x"
    count = len(node.requests)
    refused = [
        ({**json_type, "Origin": "http://evil.example"}, {"action": "pause"}, 403, "another origin"),
        (json_type, {"action": "pause"}, 403, "no Origin"),
        ({**json_type, "Host": "evil.example", "Origin": "http://evil.example"}, {"action": "pause"}, 403, "loopback"),
        ({"Content-Type": "text/plain", "Origin": f"http://{own}"}, {"action": "pause"}, 415, "JSON"),
        ({**json_type, "Origin": f"http://{own}"}, {"action": "push", "force": [0, 0, 1e6], "duration": 1}, 400,
         "stronger than"),
        ({**json_type, "Origin": f"http://{own}"}, b"{not json", 400, "malformed JSON"),
    ]
    for headers, body, code, message in refused:
        status, answer = _post(api + "control", body, headers)
        assert status == code and message in answer["message"], (headers, answer)
        assert answer["ok"] is False
    assert len(node.requests) == count, "a refused request reached the node"


def test_console_websocket_broadcasts_to_same_origin_pages_only(console) -> None:
    server, node = console
    own = f"{LOOPBACK}:{server.port}"
    fields = {"type": "fields", "groups": [["/a/x"]], "plot": "/a/x", "error": None}
    node.broadcast(fields)

    async def exchange() -> list[dict]:
        request = tornado.httpclient.HTTPRequest(f"ws://{own}/console/ws", headers={"Origin": f"http://{own}"})
        ws = await tornado.websocket.websocket_connect(request)
        received = [json.loads(await asyncio.wait_for(ws.read_message(), 10))]
        node.broadcast({"type": "data", "series": {"/a/x": [[1.0], [2.0]]}})
        received.append(json.loads(await asyncio.wait_for(ws.read_message(), 10)))
        ws.close()
        return received

    assert asyncio.run(exchange()) == [fields, {"type": "data", "series": {"/a/x": [[1.0], [2.0]]}}]

    async def late_page() -> list[dict]:
        request = tornado.httpclient.HTTPRequest(f"ws://{own}/console/ws", headers={"Origin": f"http://{own}"})
        ws = await tornado.websocket.websocket_connect(request)
        received = [json.loads(await asyncio.wait_for(ws.read_message(), 10)) for _ in range(2)]
        ws.close()
        return received

    assert asyncio.run(late_page()) == [fields, {"type": "data", "series": {"/a/x": [[1.0], [2.0]]}}], \
        "a page that connects later gets the fields and the samples so far"

    async def foreign(headers: dict[str, str]) -> None:
        request = tornado.httpclient.HTTPRequest(f"ws://{own}/console/ws", headers=headers)
        await tornado.websocket.websocket_connect(request)

    for headers in ({"Origin": "http://evil.example"}, {}, {"Host": "evil.example", "Origin": "http://evil.example"}):
        with pytest.raises(tornado.httpclient.HTTPClientError, match="403"):
            asyncio.run(foreign(headers))
