"""The browser viewer in its own process: ``modman view --connect HOST:PORT``.

In the demo's process the master's 1 kHz loop and the stream's publisher already share one GIL; a
viewer there would make them wait for each other (docs/viewer.md measured it), so it runs as
a child process, as the paper's visualisation software is a separate program. The child is started
in its own session (a Ctrl-C in the terminal reaches the demo only, which then stops the child
with SIGTERM) and, on Linux, asked to receive SIGTERM if the demo dies without cleaning up.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Callable

from modman.errors import ModmanError

__all__ = ["ViewerProcess"]

_URL = re.compile(r"^modman view: .* at (https?://\S+)")
_BANNER = ("╭", "│", "╰", "(viser)")  # viser's own start/stop messages: the demo prints the URL itself


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Linux: deliver SIGTERM to the child when its parent dies (prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))
    except (OSError, AttributeError):
        pass


class ViewerProcess:
    """A ``modman view --connect`` child process and the thread that reads its output.

    Args:
        connect: ``host:port`` of the stream server to follow.
        host: Address the web server binds.
        port: Web server port (viser takes the next free one when it is taken; 0: any free one).
        out: Where the child's other output lines go (prefixed ``viewer:``).
    """

    def __init__(self, *, connect: str, host: str, port: int, out: Callable[[str], None]) -> None:
        self._cmd = [
            sys.executable,
            "-c",
            "from modman.cli import main; main()",
            "view",
            "--connect",
            connect,
            "--port",
            str(port),
            "--host",
            host,
        ]
        self._out = out
        self._proc: subprocess.Popen[str] | None = None
        self._reader: threading.Thread | None = None
        self._url: str | None = None
        self._ready = threading.Event()

    @property
    def pid(self) -> int | None:
        """Process id of the child, once started."""
        return None if self._proc is None else self._proc.pid

    @property
    def url(self) -> str | None:
        """The page's address, once the viewer reported it."""
        return self._url

    @property
    def returncode(self) -> int | None:
        """Exit status of the child, ``None`` while it runs."""
        return None if self._proc is None else self._proc.poll()

    def start(self, *, timeout: float = 60.0) -> str:
        """Start the child and wait until it serves the page; returns the URL.

        Raises:
            ModmanError: The viewer exited or did not report its address within ``timeout``.
        """
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._proc = subprocess.Popen(
            self._cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self._reader = threading.Thread(target=self._read, name="modman-demo-viewer-output", daemon=True)
        self._reader.start()
        if not self._ready.wait(timeout) or self._url is None:
            code = self.stop()
            why = f"exited with status {code}" if code not in (None, -signal.SIGTERM) else "did not start"
            raise ModmanError(f"demo: the viewer process {why} within {timeout:g} s (see its output above)")
        return self._url

    def stop(self, *, timeout: float = 5.0) -> int | None:
        """Terminate the child (SIGTERM, then SIGKILL after ``timeout``) and join the reader."""
        proc = self._proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=timeout)
        if self._reader is not None:
            self._reader.join(timeout=timeout)
        if proc.stdout is not None:
            proc.stdout.close()
        return proc.returncode

    def _read(self) -> None:
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        for raw in proc.stdout:
            line = raw.rstrip()
            match = _URL.match(line)
            if match and self._url is None:
                self._url = match.group(1)
                self._ready.set()
            elif line and not line.lstrip().startswith(_BANNER):
                self._out(f"viewer: {line}")
        self._ready.set()  # the child is gone: nobody waits for a URL any more
