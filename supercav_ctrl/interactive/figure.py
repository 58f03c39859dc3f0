"""The explorer's response figure: one matplotlib ``Figure`` (Agg, not pyplot) whose lines
are updated in place after each run and sent to the page as PNG bytes.

Labels, units and scales are the report's (:func:`~supercav_ctrl.report.plotting.signal_axis`:
angles in degrees).  The numerics are stated beside the figure, in the page (a caption
drawn in the figure would double the time a redraw takes: text is what Agg spends its
time on).
"""

from __future__ import annotations

import io
import math

from ..report.plotting import PLOTTED_REFERENCES, RESPONSE_PANELS, signal_axis

__all__ = ["PANELS", "ResponseFigure"]

#: Panels of the explorer: those of
#: :data:`~supercav_ctrl.report.plotting.RESPONSE_PANELS` (the loop's signal first, then
#: what it follows; references grey, commands dashed) but the velocities, then the sliding
#: variables; a panel whose first signal the loop does not have is left out.
PANELS = (*(p for p in RESPONSE_PANELS if p[0] not in ("w", "q")), ("s1",), ("s2",))
_PIN = {"color": "0.62", "lw": 1.0, "zorder": 1}


class ResponseFigure:
    """The panels of :data:`PANELS` the loop has (``signals``: its output labels)."""

    def __init__(self, signals):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.panels = [tuple(n for n in p if n in signals) for p in PANELS if p[0] in signals]
        rows = math.ceil(len(self.panels) / 2)
        self.figure = Figure(figsize=(9.6, 1.75 * rows + 0.9), dpi=80)
        FigureCanvasAgg(self.figure)  # drawn by Agg, kept by nothing but this object
        axes = self.figure.subplots(rows, 2, sharex=True, squeeze=False).ravel()
        self.axes = dict(zip((p[0] for p in self.panels), axes, strict=False))
        for ax in axes[len(self.panels):]:
            ax.set_visible(False)
        self.lines = {}  #: signal name -> its Line2D (gid: the name)
        for panel in self.panels:
            ax = self.axes[panel[0]]
            for j, name in enumerate(panel):
                if j == 0:
                    style = {"color": "C0", "lw": 1.3}
                elif name in PLOTTED_REFERENCES:
                    style = {"color": "0.35", "ls": ":" if name == "z_cmd" else "--", "lw": 1.0}
                else:
                    style = {"color": "C0", "ls": "--", "alpha": 0.7}
                self.lines[name] = ax.plot([], [], gid=name, label=name, **style)[0]
            ax.set_ylabel(signal_axis(panel[0])[0], fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=7)
        if "z" in self.axes:
            self.axes["z"].invert_yaxis()  # depth is down
            self.axes["z"].legend(fontsize=7, loc="lower right")
        for ax in axes[len(self.panels) - 2:len(self.panels)]:
            ax.set_xlabel("time [s]", fontsize=8)
            ax.xaxis.set_tick_params(labelbottom=True)
        self._title = self.figure.suptitle("", fontsize=10)
        self.figure.tight_layout(rect=(0, 0, 1, 0.97))

    def show(self, response, title: str) -> None:
        """Draw ``response`` (None: nothing finished) with ``title``."""
        for name, line in self.lines.items():
            if response is None or name not in response.output_labels:
                line.set_data([], [])
                continue
            y = response.outputs[response.output_labels.index(name)]
            line.set_data(response.time, y * signal_axis(name)[1])
        self._title.set_text(title)
        self._rescale()

    def pin(self) -> None:
        """Keep the current lines as a grey overlay (gid ``pin:NAME``)."""
        for panel in self.panels:
            x, y = self.lines[panel[0]].get_data()
            self.axes[panel[0]].plot(x, y, gid=f"pin:{panel[0]}", **_PIN)

    def unpin(self) -> None:
        """Remove every overlay."""
        for ax in self.axes.values():
            for line in [ln for ln in ax.get_lines() if str(ln.get_gid()).startswith("pin:")]:
                line.remove()
        self._rescale()

    def _rescale(self) -> None:
        for ax in self.axes.values():
            ax.relim()
            ax.autoscale_view()

    def png(self) -> bytes:
        """The figure as PNG bytes."""
        buf = io.BytesIO()
        self.figure.canvas.print_png(buf)
        return buf.getvalue()

