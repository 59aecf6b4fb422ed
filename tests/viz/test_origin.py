"""The viewer's WebSocket refuses pages of other origins at the handshake (cross-site hijacking)."""

from __future__ import annotations

import socket

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from modman import PAPER_6DOF
from modman.errors import ConfigurationError
from modman.viz import Viewer
from modman.viz.origin import allow, allowed_origins

PROTOCOL = f"viser-v{viser.__version__}"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _handshake(port: int, origin: str | None) -> int:
    """The HTTP status of a WebSocket handshake sent with ``origin`` (101: accepted)."""
    try:
        with connect(f"ws://127.0.0.1:{port}", origin=origin, subprotocols=[PROTOCOL], open_timeout=10):  # type: ignore[arg-type]
            return 101
    except InvalidStatus as exc:
        return int(exc.response.status_code)


def test_a_foreign_page_is_refused_and_the_viewers_own_page_accepted() -> None:
    port = _free_port()
    with Viewer(PAPER_6DOF, port=port, allow_origins=("https://robots.example.org",)) as viewer:
        assert viewer.port == port
        assert _handshake(port, "http://evil.example") == 403
        assert _handshake(port, f"http://evil.example:{port}") == 403
        assert _handshake(port, f"http://127.0.0.1:{port + 1}") == 403  # another local server's page
        assert _handshake(port, f"http://127.0.0.1:{port}") == 101
        assert _handshake(port, f"http://localhost:{port}") == 101
        assert _handshake(port, "https://robots.example.org") == 101  # allowed explicitly
        assert _handshake(port, None) == 101  # not a browser page


def test_any_free_port_accepts_loopback_pages_only() -> None:
    with Viewer(PAPER_6DOF, port=0) as viewer:
        assert _handshake(viewer.port, f"http://127.0.0.1:{viewer.port}") == 101
        assert _handshake(viewer.port, "http://evil.example") == 403


def test_allowed_origins_and_their_checks() -> None:
    origins = allowed_origins("127.0.0.1", 8080)
    assert "http://127.0.0.1:8080" in origins and "http://[::1]:8080" in origins
    assert all(o.endswith(":8080") for o in origins)
    assert "http://10.0.0.5:8080" in allowed_origins("10.0.0.5", 8080)
    for bad in ("robots.example.org", "ftp://x", "https://x/path", "", "http://"):
        with pytest.raises(ConfigurationError, match="must be http://host"):
            allow([bad])
