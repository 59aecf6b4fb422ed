"""The viewer in headless Chromium: the scene renders, and redraws after a topology change.

Screenshots are kept under artifacts/browser/ (gitignored). Skips only when no browser starts.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF
from modman.stream import ManualSource, StreamServer
from tests.viz.browser import (
    NoBrowserError,
    canvas_view,
    changed_pixels,
    chromium,
    save,
    screenshot,
    settled_view,
)
from tests.waiting import wait_until

pytest.importorskip("viser")
from modman.viz import Viewer

pytestmark = [pytest.mark.browser, pytest.mark.timeout(240)]
ARTIFACTS = Path(__file__).parent.parent.parent / "artifacts" / "browser"
ROBOT_PIXELS = 1500  # the arm covers far more than this at the initial camera
BENT = np.array([0.5, 0.6, 0.2, 0.7, 0.4, 0.0])


@pytest.fixture(scope="module")
def driver() -> Iterator[Any]:
    try:
        with chromium() as d:
            yield d
    except NoBrowserError as exc:
        pytest.skip(f"no headless browser: {exc}")


def body_text(driver: Any) -> str:
    from selenium.webdriver.common.by import By

    return str(driver.find_element(By.TAG_NAME, "body").text)


def open_viewer(driver: Any, viewer: Viewer) -> np.ndarray:
    driver.get(viewer.url)
    connected = wait_until(lambda: viewer.clients_seen >= 1, 60, poll=0.25)
    assert connected, "the viewer never saw the browser connect"
    view = settled_view(driver)
    assert view.size > 0, "no canvas on the page"
    assert float(view.std()) > 8.0, "the canvas is blank"
    return view


def wait_changed(driver: Any, before: np.ndarray, timeout: float = 30.0) -> np.ndarray:
    seen: list[np.ndarray] = []

    def changed() -> bool:
        seen.append(canvas_view(driver, screenshot(driver)))
        return changed_pixels(seen[-1], before) > ROBOT_PIXELS

    wait_until(changed, timeout, poll=0.3)
    return settled_view(driver) if changed_pixels(seen[-1], before) > ROBOT_PIXELS else seen[-1]


def test_standalone_viewer_draws_the_arm_and_redraws_after_a_configurator_edit(driver: Any) -> None:
    with Viewer(PAPER_6DOF, port=0) as viewer:
        viewer.set_q(BENT)
        six = open_viewer(driver, viewer)
        save(screenshot(driver), ARTIFACTS / "standalone-6dof.png")
        assert viewer.clients_connected == 1
        assert "6 DOF" in body_text(driver) and PAPER_6DOF in body_text(driver).replace("\n", "")
        # the meshes are what is drawn: hiding the robot changes many pixels
        viewer.scene.visible = False
        hidden = wait_changed(driver, six)
        save(screenshot(driver), ARTIFACTS / "standalone-hidden.png")
        assert changed_pixels(hidden, six) > ROBOT_PIXELS, "hiding the robot changed nothing on screen"
        viewer.scene.visible = True
        again = wait_changed(driver, hidden)
        assert changed_pixels(again, six) < changed_pixels(hidden, six) / 4
        # topology change: the paper's 7-DOF arm, the 1-DOF module inserted after the large joint
        viewer.attach((1, 1), "111", offset_deg=0)
        viewer.set_q(np.append(BENT, 0.0))
        seven = wait_changed(driver, again)
        save(screenshot(driver), ARTIFACTS / "standalone-7dof.png")
        assert float(seven.std()) > 8.0 and changed_pixels(seven, six) > ROBOT_PIXELS
        assert wait_until(lambda: "7 DOF" in body_text(driver), 20, poll=0.25), "the panel did not update"
        assert viewer.clients_connected == 1


def test_follow_viewer_rebuilds_when_the_stream_changes_topology(driver: Any) -> None:
    source = ManualSource(PAPER_6DOF)
    source.set_q(BENT)
    with StreamServer(source, port=0) as server, Viewer(connect=server.address, port=0) as viewer:
        assert wait_until(lambda: viewer.model is not None, 20, poll=0.25)
        six = open_viewer(driver, viewer)
        save(screenshot(driver), ARTIFACTS / "follow-6dof.png")
        assert "6 DOF" in body_text(driver)
        source.set_codes(PAPER_7DOF)  # the master reports new codes: the model is rebuilt live
        source.set_q(np.append(BENT, 0.9))
        assert wait_until(lambda: viewer.model is not None and viewer.model.dof == 7, 20, poll=0.25)
        seven = wait_changed(driver, six)
        save(screenshot(driver), ARTIFACTS / "follow-7dof.png")
        assert changed_pixels(seven, six) > ROBOT_PIXELS and float(seven.std()) > 8.0
        assert wait_until(lambda: "7 DOF" in body_text(driver), 20, poll=0.25)
        assert viewer.clients_seen >= 1 and viewer.clients_connected == 1
