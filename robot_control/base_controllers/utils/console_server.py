"""The lab console's web side, inside the meshcat server's child process (tornado, no rospy).

Routes added to the loopback meshcat server (``meshcat_server``, ``--console``):

* ``GET /console/``: the page (``console_page/``), ``/console/lib/plotly.min.js``
  from the plotly Python package (served locally: the page works offline);
* ``/console/ws``: websocket, server to page: the plotted fields and their
  decimated samples, as the viewer node sends them (a page that connects
  first gets the last ``HISTORY_SECONDS`` of them);
* ``POST /console/api/plot`` (``{"fields": "..."}``) and ``POST
  /console/api/control`` (``{"action": "push", "force": [0, 0, 20], "duration": 1}``,
  ``payload``, ``pause``, ``resume``, ``home``): answered ``{"ok", "message"}``.

Every websocket and POST must come from the console page itself
(``console.check_same_origin``: Host on the loopback, Origin = ``http://<Host>``,
JSON body): anything else gets 403 and never reaches the node. The node
(``console_ros``) is reached over a ZeroMQ PAIR socket bound to 127.0.0.1;
messages are JSON: ``{"id", ...request}`` to the node, ``{"reply": id, ...}``
and ``{"broadcast": {...}}`` back.
"""
from __future__ import annotations

import asyncio
import json
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any

import tornado.web
import tornado.websocket
import zmq
from zmq.eventloop.zmqstream import ZMQStream

from .console import ControlError, ControlRequest, OriginError, check_same_origin

#: The page's own files.
PAGE_DIR = Path(__file__).resolve().parent / "console_page"
#: Seconds the server waits for the node's answer to a request.
REQUEST_TIMEOUT = 10.0
#: Largest request body accepted, bytes.
MAX_BODY = 16_384
#: Samples a page gets when it connects: the last this many s of ROS time.
HISTORY_SECONDS = 60.0


def plotly_dir() -> Path:
    """Folder of ``plotly.min.js`` in the installed plotly package."""
    import plotly

    folder = Path(plotly.__file__).resolve().parent / "package_data"
    if not (folder / "plotly.min.js").is_file():
        raise FileNotFoundError(f"plotly.min.js not found in {folder}: reinstall plotly (requirements.txt)")
    return folder


class ConsoleHub:
    """The link to the viewer node and the pages' websockets (runs on the server's IOLoop)."""

    def __init__(self, host: str) -> None:
        self._socket = zmq.Context.instance().socket(zmq.PAIR)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.bind(f"tcp://{host}:*")
        #: Where the node connects.
        self.url = self._socket.getsockopt(zmq.LAST_ENDPOINT).decode()
        self._stream = ZMQStream(self._socket)
        self._stream.on_recv(self._on_node)
        self._pages: set[tornado.websocket.WebSocketHandler] = set()
        self._pending: dict[int, asyncio.Future] = {}
        self._next_id = 0
        #: The last ``fields`` broadcast and the data since (newest time, text): what a page gets first.
        self._fields: str | None = None
        self._history: deque[tuple[float, str]] = deque()

    def _on_node(self, frames: list[bytes]) -> None:
        message = json.loads(frames[-1])
        if "reply" in message:
            future = self._pending.pop(int(message["reply"]), None)
            if future is not None and not future.done():
                future.set_result(message)
            return
        payload = message.get("broadcast")
        if payload is None:
            return
        text = json.dumps(payload)
        if payload.get("type") == "fields":
            self._fields = text
            self._history.clear()
        elif payload.get("type") == "data":
            self._remember(payload, text)
        for page in list(self._pages):
            self._send(page, text)

    def _remember(self, payload: dict[str, Any], text: str) -> None:
        times = [t for series in payload.get("series", {}).values() for t in series[0]]
        if not times:
            return
        newest = max(times)
        if self._history and newest < self._history[-1][0]:
            self._history.clear()
        self._history.append((newest, text))
        while self._history[0][0] < newest - HISTORY_SECONDS:
            self._history.popleft()

    @staticmethod
    def _send(page: tornado.websocket.WebSocketHandler, text: str) -> None:
        try:
            page.write_message(text)
        except tornado.websocket.WebSocketClosedError:
            pass

    def add_page(self, page: tornado.websocket.WebSocketHandler) -> None:
        self._pages.add(page)
        if self._fields is not None:
            self._send(page, self._fields)
            for _, text in self._history:
                self._send(page, text)

    def remove_page(self, page: tornado.websocket.WebSocketHandler) -> None:
        self._pages.discard(page)

    async def request(self, body: dict[str, Any]) -> dict[str, Any]:
        """Forward a checked request to the node; its answer (``ok``, ``message``, ...)."""
        self._next_id += 1
        request_id = self._next_id
        future: asyncio.Future = asyncio.get_running_loop().create_future()
        self._pending[request_id] = future
        self._stream.send(json.dumps({"id": request_id, **body}).encode())
        try:
            return await asyncio.wait_for(future, REQUEST_TIMEOUT)
        except asyncio.TimeoutError:
            self._pending.pop(request_id, None)
            return {"ok": False, "message": f"refused: the viewer node did not answer within {REQUEST_TIMEOUT:g} s"}


def _origin_problem(request: Any) -> str | None:
    try:
        check_same_origin(request.headers.get("Host"), request.headers.get("Origin"))
    except OriginError as exc:
        return str(exc)
    return None


class ConsoleSocket(tornado.websocket.WebSocketHandler):
    """The page's data channel (server to page only)."""

    def initialize(self, hub: ConsoleHub) -> None:
        self._hub = hub

    def prepare(self) -> None:
        """Refuse the handshake unless Host and Origin are the console page's (tornado alone lets
        a same-origin request with a foreign Host, and a request without Origin, through)."""
        problem = _origin_problem(self.request)
        if problem is not None:
            raise tornado.web.HTTPError(403, problem)

    def check_origin(self, origin: str) -> bool:
        return _origin_problem(self.request) is None

    def open(self, *args: str, **kwargs: str) -> None:
        self._hub.add_page(self)

    def on_message(self, message: str | bytes) -> None:
        """The page sends nothing here (requests go through POST, where they are checked)."""

    def on_close(self) -> None:
        self._hub.remove_page(self)


class ConsoleApi(tornado.web.RequestHandler):
    """``POST /console/api/plot`` and ``/console/api/control``: checked here, answered by the node."""

    def initialize(self, hub: ConsoleHub) -> None:
        self._hub = hub

    def _answer(self, status: int, message: str) -> None:
        self.set_status(status)
        self.finish({"ok": False, "message": message})

    async def post(self, endpoint: str) -> None:
        problem = _origin_problem(self.request)
        if problem is not None:
            self._answer(403, problem)
            return
        if not self.request.headers.get("Content-Type", "").startswith("application/json"):
            self._answer(415, "refused: the body must be JSON (Content-Type: application/json)")
            return
        if len(self.request.body) > MAX_BODY:
            self._answer(413, f"refused: request larger than {MAX_BODY} bytes")
            return
        try:
            body = json.loads(self.request.body)
        except ValueError as exc:
            self._answer(400, f"refused: malformed JSON ({exc})")
            return
        if not isinstance(body, dict):
            self._answer(400, "refused: the body must be a JSON object")
            return
        if endpoint == "plot":
            fields = body.get("fields")
            if not isinstance(fields, str):
                self._answer(400, f"refused: fields must be a string, got {fields!r}")
                return
            self.finish(await self._hub.request({"action": "plot", "fields": fields}))
            return
        if endpoint == "control":
            try:
                control = ControlRequest.parse(body)
            except ControlError as exc:
                self._answer(400, f"refused: {exc}")
                return
            self.finish(await self._hub.request({"action": "control", "control": asdict(control)}))
            return
        self._answer(404, f"no console endpoint {endpoint!r} (plot, control)")


def console_routes(hub: ConsoleHub) -> list[tuple]:
    """tornado routes of the console (put them before meshcat's own)."""
    return [
        (r"/console", tornado.web.RedirectHandler, {"url": "/console/"}),
        (r"/console/ws", ConsoleSocket, {"hub": hub}),
        (r"/console/api/(\w+)", ConsoleApi, {"hub": hub}),
        (r"/console/lib/(plotly\.min\.js)", tornado.web.StaticFileHandler, {"path": str(plotly_dir())}),
        (r"/console/(.*)", tornado.web.StaticFileHandler, {"path": str(PAGE_DIR), "default_filename": "index.html"}),
    ]
