"""The standalone viewer's joint sliders (one per model joint, within its limits)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from modman.model import Model
from modman.typing import Array

__all__ = ["JointSliders"]


class JointSliders:
    """Sliders that set the joint values; ``on_change(q)`` runs on every user move.

    Args:
        gui: ``server.gui``.
        on_change: Called with the new ``(n,)`` configuration.
    """

    def __init__(self, gui: Any, on_change: Callable[[Array], None]) -> None:
        self._gui = gui
        self._on_change = on_change
        self._sliders: list[Any] = []
        self._q = np.zeros(0)
        self._quiet = False
        self._folder = gui.add_folder("Joints")
        with self._folder:
            self.animate = gui.add_checkbox("Animate", initial_value=False, hint="A smooth scripted motion.")
            row = gui.add_button_group("Set", options=("zero", "random"))
        row.on_click(lambda event: self._preset(event.target.value))
        self._rng = np.random.default_rng()

    @property
    def q(self) -> Array:
        """The slider values."""
        return self._q.copy()

    @property
    def handles(self) -> tuple[Any, ...]:
        """The slider handles, in model joint order."""
        return tuple(self._sliders)

    def set_model(self, model: Model) -> None:
        """One slider per joint of ``model``, at zero."""
        for slider in self._sliders:
            slider.remove()
        self._sliders = []
        self._q = model.zero()
        self._lower = np.maximum(model.lower, -math.pi)
        self._upper = np.minimum(model.upper, math.pi)
        with self._folder:
            for k, joint in enumerate(model.joints):
                unit = "m" if joint.type == "prismatic" else "rad"
                slider = self._gui.add_slider(
                    f"{joint.name} ({unit})",
                    min=float(self._lower[k]),
                    max=float(self._upper[k]),
                    step=0.001,
                    initial_value=0.0 if self._lower[k] <= 0.0 <= self._upper[k] else float(self._lower[k]),
                )
                slider.on_update(lambda event, k=k: self._moved(k, event.target.value))
                self._sliders.append(slider)
                self._q[k] = slider.value

    def set_values(self, q: Array) -> None:
        """Show ``q`` on the sliders without calling ``on_change``."""
        self._quiet = True
        try:
            for k, slider in enumerate(self._sliders):
                slider.value = float(np.clip(q[k], self._lower[k], self._upper[k]))
            self._q = np.asarray(q, dtype=np.float64).copy()
        finally:
            self._quiet = False

    def _moved(self, k: int, value: float) -> None:
        if self._quiet or k >= len(self._q):
            return
        self._q[k] = value
        self._on_change(self._q.copy())

    def _preset(self, which: str) -> None:
        if not self._sliders:
            return
        q = np.zeros(len(self._sliders)) if which == "zero" else self._rng.uniform(self._lower, self._upper)
        q = np.clip(q, self._lower, self._upper)
        self.set_values(q)
        self._on_change(self._q.copy())
