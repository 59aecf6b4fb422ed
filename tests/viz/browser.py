"""Headless Chromium for the browser tests (Debian's chromium + chromedriver, via selenium).

``python -m tests.viz.browser docs/img/viewer.png`` remakes the README screenshot,
``python -m tests.viz.browser --demo docs/img/demo.png`` the one of ``modman demo``.
"""

from __future__ import annotations

import io
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from tests.waiting import wait_until

FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-dev-shm-usage",
    "--use-angle=swiftshader",  # WebGL in software: there is no GPU here
    "--enable-unsafe-swiftshader",
)
PANEL_PX = 360  # the viewer's side panel covers the right of the canvas


class NoBrowserError(Exception):
    """Chromium or its driver is missing or does not start."""


@contextmanager
def chromium(width: int = 1280, height: int = 800) -> Iterator[Any]:
    """A headless Chromium driven by selenium, with a fresh profile; raises NoBrowserError."""
    try:
        from selenium import webdriver
        from selenium.common.exceptions import WebDriverException
        from selenium.webdriver.chrome.service import Service
    except ImportError as exc:
        raise NoBrowserError(f"selenium is not installed ({exc})") from None
    binary = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if binary is None or driver_path is None:
        raise NoBrowserError(
            "Debian's chromium and chromium-driver are not installed (scripts/system-deps.sh)"
        )
    with tempfile.TemporaryDirectory(prefix="modman-chromium-") as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = binary
        for flag in (*FLAGS, f"--window-size={width},{height}", f"--user-data-dir={profile}"):
            options.add_argument(flag)
        try:
            driver = webdriver.Chrome(service=Service(driver_path), options=options)
        except WebDriverException as exc:
            raise NoBrowserError(f"chromium does not start: {str(exc).splitlines()[0]}") from None
        try:
            driver.set_page_load_timeout(60)
            yield driver
        finally:
            driver.quit()


def screenshot(driver: Any) -> np.ndarray:
    """The page as an ``(H, W, 3)`` uint8 array."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))


def canvas_view(driver: Any, image: np.ndarray) -> np.ndarray:
    """The part of the screenshot showing the 3D canvas, without the side panel."""
    from selenium.webdriver.common.by import By

    rects = [c.rect for c in driver.find_elements(By.TAG_NAME, "canvas")]
    if not rects:
        return image[:0, :0]
    r = max(rects, key=lambda r: r["width"] * r["height"])
    x0, y0 = int(r["x"]), int(r["y"])
    x1, y1 = int(r["x"] + r["width"]) - PANEL_PX, int(r["y"] + r["height"])
    return image[y0:y1, x0 : max(x0, x1)]


def changed_pixels(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> int:
    """Pixels whose largest channel difference exceeds ``threshold``."""
    if a.shape != b.shape:
        return int(max(a.size, b.size) // 3)
    return int((np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1) > threshold).sum())


def settled_view(driver: Any, timeout: float = 30.0) -> np.ndarray:
    """Wait until the canvas shows something (not blank) that stopped changing; return it."""
    last: list[np.ndarray] = []

    def settled() -> bool:
        view = canvas_view(driver, screenshot(driver))
        ok = view.size > 0 and float(view.std()) > 8.0 and bool(last) and changed_pixels(view, last[-1]) < 50
        last.append(view)
        return ok

    wait_until(settled, timeout, poll=0.3)
    return last[-1]


def hide_notifications(driver: Any) -> None:
    """Remove toast notifications (e.g. 'software WebGL rendering detected') from the page."""
    driver.execute_script("document.querySelectorAll('.mantine-Notifications-root').forEach(e => e.remove())")


def save(image: np.ndarray, path: Path) -> Path:
    """Write an image as PNG."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path


def _readme_screenshot(path: Path) -> None:
    """The 6-DOF arm following a scripted stream, with trail and live plots."""
    from modman import PAPER_6DOF
    from modman.stream import ScriptedSource, StreamServer
    from modman.viz import Viewer

    source = ScriptedSource(PAPER_6DOF, lag_s=0.08, period_s=8.0, amplitude=0.6)
    with (
        StreamServer(source, port=0) as server,
        Viewer(connect=server.address, port=0) as viewer,
        chromium(1500, 950) as driver,
    ):
        driver.get(viewer.url)
        wait_until(lambda: viewer.clients_seen > 0, 30, poll=0.25)
        time.sleep(12.0)  # a full 10 s window of plot (the first seconds compete with the browser start)
        hide_notifications(driver)
        time.sleep(0.5)
        save(screenshot(driver), path)
    print("wrote", path)


def _demo_screenshot(path: Path, *, step: str = "7-DOF: Cartesian line", after: float = 3.0) -> None:
    """``modman demo`` in its processes, seen by a browser ``after`` seconds into ``step``."""
    import os
    import re
    import signal
    import subprocess

    cmd = [sys.executable, "-c", "from modman.cli import main; main()", "demo", "--port", "0"]
    cmd += ["--stream-port", "0"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert proc.stdout is not None
    try:
        url = None
        with chromium(1500, 950) as driver:
            for line in proc.stdout:
                print(line.rstrip())
                if url is None and (m := re.search(r"viewer at (http://\S+)", line)):
                    url = m.group(1)
                    driver.get(url)
                if step in line:
                    time.sleep(after)
                    hide_notifications(driver)
                    time.sleep(0.5)
                    save(screenshot(driver), path)
                    break
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    print("wrote", path, "demo exit status", proc.returncode)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--demo":
        _demo_screenshot(Path(sys.argv[2] if len(sys.argv) > 2 else "docs/img/demo.png"))
    else:
        _readme_screenshot(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img/viewer.png"))
