"""The viewer's WebSocket handshake accepts only its own page's ``Origin``.

A browser sends the ``Origin`` of the page that opens a WebSocket, and lets any page open one to
any address, ``127.0.0.1`` included. Without a check, a web page the user has open elsewhere could
connect to a viewer on this machine, set the configurator's codes and press its buttons
(cross-site WebSocket hijacking). The defence the WebSocket RFC prescribes (RFC 6455, 10.2) is to
refuse, at the handshake, every ``Origin`` but the server's own: ``http://127.0.0.1:PORT``,
``http://localhost:PORT`` and ``http://[::1]:PORT`` for a viewer on the loopback interface, the
bound address (and the machine's names, for ``0.0.0.0``) for a remote one, and what the user allows
explicitly (``--allow-origin``, for a reverse proxy). A client that sends no ``Origin`` is not a
browser page and is let through (a script can connect anyway: the check is against pages).

viser (1.1) gives no hook for this, but builds its server with ``websockets``, whose ``serve``
takes an ``origins`` list and refuses the others with HTTP 403 before any message is read. We
hand viser's server module a stand-in for the ``websockets`` package that adds that list to its
``serve`` call and forwards everything else, so nothing outside viser's server changes.
:func:`install` fails loudly if viser's module no longer looks as expected, rather than serving
without the check.
"""

from __future__ import annotations

import re
import socket
import threading
from collections.abc import Iterable
from typing import Any

from modman.errors import ConfigurationError

__all__ = ["allow", "allowed_origins", "install"]

_LOOPBACK = ("127.0.0.1", "localhost", "::1")
_ANY_PORT = re.compile(r"^https?://(127\.0\.0\.1|localhost|\[::1\]):[0-9]{1,5}$")
"""For a viewer asked for any free port (``port=0``): the loopback names with any port."""
_extra: set[str] = set()
_lock = threading.Lock()
_installed = False


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def allowed_origins(host: str, port: int, extra: Iterable[str] = ()) -> tuple[str, ...]:
    """Every ``Origin`` a viewer bound to ``host:port`` accepts (``http`` and ``https``).

    Args:
        host: The bound address.
        port: The bound port.
        extra: Origins allowed explicitly (e.g. ``https://robots.example.org``).
    """
    names = set(_LOOPBACK)
    if host not in _LOOPBACK:
        names.add(host)
    if host in ("0.0.0.0", "::"):  # every interface: the names a browser may use for this machine
        try:
            hostname = socket.gethostname()
            names.add(hostname)
            names.update(socket.gethostbyname_ex(hostname)[2])
        except OSError:  # no resolvable name: the loopback names and --allow-origin remain
            pass
    out = {f"{scheme}://{_url_host(name)}:{port}" for name in names for scheme in ("http", "https")}
    out.update(extra)
    return tuple(sorted(out))


def allow(origins: Iterable[str]) -> tuple[str, ...]:
    """Also accept ``origins`` (``scheme://host[:port]``, as a browser sends them) on every viewer
    of this process; returns them checked.

    Raises:
        ConfigurationError: An origin that is not ``http(s)://host[:port]`` with no path.
    """
    checked = []
    for origin in origins:
        scheme, sep, rest = origin.partition("://") if isinstance(origin, str) else ("", "", "")
        if scheme not in ("http", "https") or not sep or not rest or "/" in rest or " " in rest:
            raise ConfigurationError(
                f"allowed origin {origin!r} must be http://host[:port] or https://host[:port], "
                "with no path (as a browser sends it)"
            )
        checked.append(origin)
    with _lock:
        _extra.update(checked)
    return tuple(checked)


class _Forward:
    """Attribute access forwarded to ``real``, except for the names in ``overrides``."""

    def __init__(self, real: Any, **overrides: Any) -> None:
        self._real = real
        self._overrides = overrides

    def __getattr__(self, name: str) -> Any:
        if name in self._overrides:
            return self._overrides[name]
        return getattr(self._real, name)


def install() -> None:
    """Make viser's WebSocket server check the ``Origin`` of every handshake (idempotent).

    Raises:
        ModmanError: viser's server module is not what this was written against (then no viewer
            may start without the check).
    """
    global _installed
    with _lock:
        if _installed:
            return
        import websockets
        import websockets.asyncio.server as ws_server
        from viser.infra import _infra

        if getattr(_infra, "websockets", None) is not websockets or not hasattr(ws_server, "serve"):
            from modman.errors import ModmanError

            raise ModmanError(
                "this viser version builds its server differently; the viewer's Origin check cannot be "
                "installed (modman was written against viser 1.1)"
            )
        real_serve = ws_server.serve

        def serve(handler: Any, host: Any = None, port: Any = None, **kwargs: Any) -> Any:
            with _lock:
                extra = tuple(_extra)
            if kwargs.get("origins") is None:
                origins: list[Any] = [*allowed_origins(str(host), int(port or 0), extra), None]
                if not port:  # any free port: not known until bound, so any port of these names
                    origins.append(_ANY_PORT)
                kwargs["origins"] = origins
            return real_serve(handler, host, port, **kwargs)

        server_ns = _Forward(ws_server, serve=serve)
        asyncio_ns = _Forward(websockets.asyncio, server=server_ns)
        _infra.websockets = _Forward(websockets, asyncio=asyncio_ns)  # type: ignore[assignment]
        _installed = True
