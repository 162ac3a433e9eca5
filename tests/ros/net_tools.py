"""Which local addresses listen on a TCP port, read from /proc/net/tcp and /proc/net/tcp6 (Linux).

Shared by the web viewer's tests: ``viewer_checker.py`` (a rostest node of
this folder) and ``tests/unit/test_viewer_server.py`` (which puts this
folder on ``sys.path`` itself).
"""

from __future__ import annotations

from pathlib import Path

#: 127.0.0.1 as /proc/net/tcp writes a local address (hex, in the kernel's byte order).
LOOPBACK_HEX = "0100007F"
#: The socket state LISTEN in /proc/net/tcp{,6}.
_LISTEN = "0A"


def listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp{,6}) of the sockets listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, port_hex = fields[1].rsplit(":", 1)
            if fields[3] == _LISTEN and int(port_hex, 16) == port:
                found.append(address)
    return found
