"""Live uPlot charts of the followed stream: joint positions and tracking error."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.model import Model
from modman.viz.history import TimeSeries

__all__ = ["PALETTE", "LivePlots"]

PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)


class LivePlots:
    """Two charts over the last ``window_s`` seconds: ``q`` and ``q_ref - q`` per joint.

    Args:
        gui: ``server.gui`` of the viewer.
        window_s: Seconds of history shown.
        rate_hz: Samples per second appended (the viewer's redraw rate).
    """

    def __init__(self, gui: Any, *, window_s: float = 10.0, rate_hz: float = 30.0) -> None:
        self._gui = gui
        self._capacity = max(2, int(window_s * rate_hz))
        self._folder = gui.add_folder("Plots")
        with self._folder:
            self._note = gui.add_markdown("Waiting for the stream.")
        self._handles: list[Any] = []
        self._model: Model | None = None
        self._q: TimeSeries | None = None
        self._err: TimeSeries | None = None
        self._has_ref = False
        self._t0: float | None = None

    @property
    def handles(self) -> tuple[Any, ...]:
        """The uPlot handles shown (none until two samples arrived)."""
        return tuple(self._handles)

    @property
    def has_reference(self) -> bool:
        """The stream carries commanded positions, so the tracking-error chart is shown."""
        return self._has_ref

    def set_model(self, model: Model) -> None:
        """Start over for a new topology (the charts have one series per joint)."""
        for handle in self._handles:
            handle.remove()
        self._handles = []
        self._model = model
        self._q = TimeSeries(self._capacity, model.dof)
        self._err = TimeSeries(self._capacity, model.dof)
        self._has_ref = False
        self._t0 = None
        self._note.content = f"{model.dof} joints of {model.codes}."

    def append(self, t: float, q: NDArray[np.float64], q_ref: NDArray[np.float64] | None) -> None:
        """Add one sample (source time ``t``)."""
        if self._q is None or self._err is None:
            return
        if self._t0 is None:
            self._t0 = t
        self._q.append(t - self._t0, q)
        if q_ref is not None:
            self._has_ref = True
            self._err.append(t - self._t0, q_ref - q)

    def push(self) -> None:
        """Send the current windows to the browsers."""
        model, qs, errs = self._model, self._q, self._err
        if model is None or qs is None or errs is None or len(qs) < 2:
            return
        if not self._handles or (self._has_ref and len(self._handles) == 1):
            self._create(model)
        t, q = qs.data()
        self._handles[0].data = (t, *q.T)
        if self._has_ref and len(errs) >= 2 and len(self._handles) > 1:
            te, e = errs.data()
            self._handles[1].data = (te, *e.T)

    def _create(self, model: Model) -> None:
        from viser import uplot

        for handle in self._handles:
            handle.remove()
        self._handles = []
        series = [uplot.Series(label="t (s)")] + [
            uplot.Series(label=name, stroke=PALETTE[k % len(PALETTE)], width=1.5)
            for k, name in enumerate(model.joint_names)
        ]
        charts = [("joint positions (rad, m)", self._q)]
        if self._has_ref:
            charts.append(("tracking error q_ref - q", self._err))
        with self._folder:
            for title, data in charts:
                assert data is not None
                t, v = data.data()
                self._handles.append(
                    self._gui.add_uplot(
                        data=(t, *v.T),
                        series=tuple(series),
                        title=title,
                        scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                        legend=uplot.Legend(show=True, live=False),
                        aspect=1.6,
                    )
                )
        if not self._has_ref:
            self._note.content = (
                f"{model.dof} joints of {model.codes}. The stream carries no commanded positions "
                "(q_ref), so there is no tracking error to plot."
            )
        else:
            self._note.content = f"{model.dof} joints of {model.codes}."
