"""A meshcat server that listens on 127.0.0.1 only, run as a child process (no rospy).

meshcat 0.3.2's own server (``meshcat-server``) binds its web server on
every interface (tornado's ``listen(port)`` without an address) and only
*prints* 127.0.0.1. Anyone on the network could then watch the robot and,
through the websocket, feed images into the bridge. This module runs the
same bridge (``meshcat.servers.zmqserver.ZMQWebSocketBridge``: static viewer
files shipped in the meshcat package, websocket, scene tree) with both of
its sockets bound to the loopback address:

* the web server (HTTP + websocket) on ``127.0.0.1:<port>`` (0 = a free port);
* the ZeroMQ command socket on ``tcp://127.0.0.1:<free port>``;
* with ``--console``, the lab console's page and its API under ``/console/``
  (``console_server``) and the ZeroMQ link to the viewer node on another
  ``tcp://127.0.0.1:<free port>`` (printed as ``console_url=...``).

Run it with ``python -m base_controllers.utils.meshcat_server --port 7000``
(``--watch-stdin``: stop when standard input closes, i.e. when the parent
exits; ``start_server`` passes it); it prints ``zmq_url=...``, ``web_url=...`` and ``bound=<host>:<port>,...``
(the addresses its sockets really listen on) once ready, or a line
``error=<message>`` and exit code 3 when the port cannot be taken.
``start_server(port)`` does that from Python and returns a handle.
"""
from __future__ import annotations

import argparse
import errno
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The only address the server listens on.
LOOPBACK = "127.0.0.1"
#: Default web port (meshcat's own default).
DEFAULT_PORT = 7000
#: Exit code of the server process when its web port cannot be bound.
EXIT_PORT_UNAVAILABLE = 3
#: How long ``start_server`` waits for the child to report ready, s of wall time.
START_TIMEOUT = 20.0


class ViewerServerError(RuntimeError):
    """The meshcat server cannot start (bad port, port in use, child died)."""


def check_port(port: Any) -> int:
    """``port`` as an int in [0, 65535] (0 = pick a free one); ViewerServerError otherwise."""
    if isinstance(port, bool):
        raise ViewerServerError(f"viewer_port must be an integer in [0, 65535] (0 = a free port), got {port!r}")
    try:
        value = int(str(port).strip())
    except ValueError:
        raise ViewerServerError(
            f"viewer_port must be an integer in [0, 65535] (0 = a free port), got {port!r}"
        ) from None
    if not 0 <= value <= 65535:
        raise ViewerServerError(f"viewer_port must be an integer in [0, 65535] (0 = a free port), got {port!r}")
    return value


@dataclass
class MeshcatServer:
    """Handle of a running loopback meshcat server (child process)."""

    process: subprocess.Popen
    zmq_url: str
    web_url: str
    bound: list[tuple[str, int]] = field(default_factory=list)
    #: ZeroMQ address of the console's link to the viewer node ("" without the console).
    console_url: str = ""

    @property
    def console_page(self) -> str:
        """Address of the console page ("" without the console)."""
        return f"http://{LOOPBACK}:{self.port}/console/" if self.console_url else ""

    @property
    def port(self) -> int:
        """The web server's TCP port."""
        return self.bound[0][1]

    def close(self, timeout: float = 5.0) -> None:
        """Stop the server process (SIGTERM, then SIGKILL after ``timeout`` s)."""
        if self.process.poll() is not None:
            return
        self.process.terminate()
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()

    def __enter__(self) -> "MeshcatServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _parse_ready_lines(lines: dict[str, str]) -> tuple[str, str, list[tuple[str, int]]]:
    bound = []
    for item in lines["bound"].split(","):
        host, _, port = item.rpartition(":")
        bound.append((host, int(port)))
    return lines["zmq_url"], lines["web_url"], bound


def start_server(port: Any = DEFAULT_PORT, timeout: float = START_TIMEOUT, console: bool = False) -> MeshcatServer:
    """Start the loopback meshcat server on web port ``port`` (0 = a free one) and wait until it is ready.

    ``console``: also serve the lab console (``/console/``, ``console_server``).

    Raises ViewerServerError with the reason (bad port, port in use, the
    child died or did not answer in ``timeout`` s of wall time), and when a
    socket is bound to anything but 127.0.0.1.
    """
    web_port = check_port(port)
    env = dict(os.environ)
    package_root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = package_root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    process = subprocess.Popen(
        [sys.executable, "-u", "-m", "base_controllers.utils.meshcat_server", "--port", str(web_port), "--watch-stdin",
         *(["--console"] if console else [])],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env=env,
        text=True,
        start_new_session=True,
    )
    lines: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    assert process.stdout is not None
    while "bound" not in lines:
        if time.monotonic() > deadline:
            process.kill()
            process.wait()
            raise ViewerServerError(f"meshcat server did not report ready within {timeout} s")
        line = process.stdout.readline()
        if not line:
            process.wait()
            reason = lines.get("error", f"exited with code {process.returncode}")
            raise ViewerServerError(f"meshcat server on {LOOPBACK}:{web_port} cannot start: {reason}")
        key, sep, value = line.strip().partition("=")
        if sep:
            lines[key] = value
    zmq_url, web_url, bound = _parse_ready_lines(lines)
    server = MeshcatServer(process=process, zmq_url=zmq_url, web_url=web_url, bound=bound,
                           console_url=lines.get("console_url", ""))
    exposed = [f"{host}:{p}" for host, p in bound if host != LOOPBACK]
    if exposed:
        server.close()
        raise ViewerServerError(f"meshcat server bound beyond loopback: {exposed}")
    return server


# ---------------------------------------------------------------------- child process


def _loopback_bridge_class() -> type:
    """``ZMQWebSocketBridge`` with its web server and ZeroMQ socket on 127.0.0.1 (imported in the child only)."""
    import tornado.httpserver
    import tornado.netutil
    import tornado.web
    import zmq
    from meshcat.servers import zmqserver

    class LoopbackApplication(tornado.web.Application):
        """A tornado application whose ``listen`` binds 127.0.0.1 only and remembers the port it got."""

        bound: list[tuple[str, int]] = []

        def listen(self, port: int, address: str = "", **kwargs: Any) -> tornado.httpserver.HTTPServer:
            sockets = tornado.netutil.bind_sockets(port, address=LOOPBACK)
            server = tornado.httpserver.HTTPServer(self, **kwargs)
            server.add_sockets(sockets)
            self.bound = [s.getsockname()[:2] for s in sockets]
            return server

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        """The meshcat bridge, loopback only; ``web_url`` carries the port really bound."""

        def __init__(self, port: int, console: bool = False) -> None:
            self.console = None
            if console:
                from .console_server import ConsoleHub

                self.console = ConsoleHub(LOOPBACK)
            super().__init__(zmq_url=f"tcp://{LOOPBACK}:*", host=LOOPBACK, port=port)
            self.fileserver_port = self.app.bound[0][1]
            self.web_url = f"http://{LOOPBACK}:{self.fileserver_port}/static/"

        def make_app(self) -> tornado.web.Application:
            console = []
            if self.console is not None:
                from .console_server import console_routes

                console = console_routes(self.console)
            return LoopbackApplication(
                [
                    *console,
                    (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache,
                     {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )

        def setup_zmq(self, url: str) -> tuple[Any, Any, str]:
            zmq_socket, zmq_stream, _ = super().setup_zmq(url)
            return zmq_socket, zmq_stream, zmq_socket.getsockopt(zmq.LAST_ENDPOINT).decode()

        def bound_addresses(self) -> list[tuple[str, int]]:
            """Every (host, port) the bridge listens on: web sockets first, then ZeroMQ."""
            address = self.zmq_url[len("tcp://"):] if self.zmq_url.startswith("tcp://") else self.zmq_url
            host, _, port = address.rpartition(":")
            extra = []
            if self.console is not None:
                console_host, _, console_port = self.console.url[len("tcp://"):].rpartition(":")
                extra.append((console_host, int(console_port)))
            return [*self.app.bound, (host, int(port)), *extra]

    return LoopbackBridge


def _stop_when_parent_exits(loop: Any) -> None:
    """Stop serving when stdin closes: the parent never writes to it, so readable means it has exited."""
    import tornado.ioloop

    def parent_gone(_fd: int, _events: int) -> None:
        loop.stop()

    loop.add_handler(sys.stdin.fileno(), parent_gone, tornado.ioloop.IOLoop.READ)


def main(argv: list[str] | None = None) -> int:
    """Child entry point: serve until terminated; exit code 3 when the web port cannot be bound."""
    parser = argparse.ArgumentParser(description="meshcat server bound to 127.0.0.1 only")
    parser.add_argument("--port", default=str(DEFAULT_PORT), help="web port, 0 = a free one")
    parser.add_argument("--watch-stdin", action="store_true", help="stop when standard input closes (parent gone)")
    parser.add_argument("--console", action="store_true", help="also serve the lab console under /console/")
    args = parser.parse_args(argv)
    try:
        port = check_port(args.port)
        bridge = _loopback_bridge_class()(port, console=args.console)
    except ViewerServerError as exc:
        print(f"error={exc}", flush=True)
        return EXIT_PORT_UNAVAILABLE
    except OSError as exc:
        reason = "port in use" if exc.errno == errno.EADDRINUSE else exc.strerror
        print(f"error={reason} ({LOOPBACK}:{args.port}: {exc})", flush=True)
        return EXIT_PORT_UNAVAILABLE
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    if bridge.console is not None:
        print(f"console_url={bridge.console.url}", flush=True)
    print("bound=" + ",".join(f"{h}:{p}" for h, p in bridge.bound_addresses()), flush=True)
    if args.watch_stdin:
        _stop_when_parent_exits(bridge.ioloop)
    bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
