"""The page's controls and readouts (viser GUI, shared by every tab).

Each input writes one field of :class:`~qpik.web.settings.Settings`; the loop builds
the new controller or refuses the value (:class:`~qpik.QpikError`), and a refused
value is shown under the controls and the input goes back to the running value — the
controller keeps running with what it had.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
import viser.uplot

from .. import backends
from ..exceptions import QpikError
from ..solver import LIMIT_MODES
from .access import Access
from .loop import ControllerLoop
from .readouts import History, Readout
from .settings import SCHEDULES, Settings

DAMPING_MAX = 0.5
"""Top of the λ slider (task units per rad/s); larger values can be typed in a file."""
_EMPTY = np.zeros(2)  # the plot's first data: two samples, none measured yet


def _fmt(x: float, spec: str) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


class ControlPanel:
    """Builds the controls into ``gui`` and shows readouts.

    Args:
        gui: ``server.gui`` (every tab sees the same inputs).
        access: Which tabs may change the inputs (:class:`~qpik.web.access.Access`);
            None: every tab.
        loop: The controller loop the inputs change.
        title: Heading of the panel.
        on_reset: Called by "reset to home" (moves arm, target and gizmo).
        on_out_of_reach: Called by "go out of reach".
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        loop: ControllerLoop,
        title: str,
        on_reset: Callable[[], None],
        on_out_of_reach: Callable[[], None],
        access: Access | None = None,
    ):
        self.loop = loop
        self.access = access
        self._reverting = threading.local()
        self._changing = threading.RLock()  # one change at a time, whichever tab sent it
        gui.add_markdown(f"**qpik teleop** · {title}")
        with gui.add_folder("Solver"):
            self.inputs = _add_inputs(gui, loop.settings)
        self.message = gui.add_markdown("")
        self.reset_button = gui.add_button("reset to home")
        self.reach_button = gui.add_button(
            "go out of reach", hint="target 5 cm outside the workspace"
        )
        self.reset_button.on_click(lambda event: self._guarded(on_reset, event))
        self.reach_button.on_click(lambda event: self._guarded(on_out_of_reach, event))
        for name, handle in self.inputs.items():
            handle.on_update(lambda event, name=name: self._changed(name, event))
        with gui.add_folder("Readouts"):
            self.readouts = gui.add_markdown("waiting for the first tick")
            self.plot = _add_plot(gui)

    # -- inputs -------------------------------------------------------------------
    def _allowed(self, event: Any) -> bool:
        return self.access is None or self.access.allows(event)

    def _changed(self, name: str, event: Any) -> None:
        """An input changed in a tab: take it, or put it back when that tab may not."""
        if self._allowed(event):
            self.change(name, event.target.value)
        elif not getattr(self._reverting, "active", False):
            self._revert(name)

    def change(self, name: str, value: Any) -> bool:
        """Set one setting; on refusal show why and put the input back. Returns
        whether the value was taken."""
        if getattr(self._reverting, "active", False):
            return False
        with self._changing:
            try:
                self.loop.apply(self.loop.settings.with_value(name, value))
            except QpikError as exc:
                self.reject(f"{name} = {value!r} rejected — {exc}")
                self._revert(name)
                return False
            self.message.content = ""
            return True

    def reject(self, text: str) -> None:
        """Show a refusal under the controls."""
        self.message.content = f"**⚠ {text}**"

    def _revert(self, name: str) -> None:
        self._reverting.active = True
        try:
            self.inputs[name].value = getattr(self.loop.settings, name)
        finally:
            self._reverting.active = False

    def _guarded(self, action: Callable[[], None], event: Any = None) -> None:
        if not self._allowed(event):
            return
        try:
            action()
        except QpikError as exc:
            self.reject(str(exc))

    # -- readouts -----------------------------------------------------------------
    def show(self, r: Readout, rate_hz: float, history: History) -> None:
        """Write the readouts, the fault (if any) and the plot."""
        fault = f"**⛔ arm holding still — {r.fault}**\n\n" if r.fault else ""
        self.readouts.content = fault + "\n".join(
            [
                f"- σ_min **{_fmt(r.sigma_min, '.4f')}**"
                f" · manipulability **{_fmt(r.manipulability, '.2e')}**",
                f"- λ **{_fmt(r.damping, '.4f')}** · status {r.status}",
                f"- error **{1e3 * r.position_error:.2f} mm**"
                f" · {_fmt(r.orientation_error, '.4f')} rad",
                f"- on speed limit: {', '.join(r.at_speed_limit) or 'none'}",
                f"- on position limit: {', '.join(r.at_position_limit) or 'none'}",
                f"- max |q̇|/limit **{_fmt(r.speed_ratio, '.2f')}**",
                f"- tick **{r.tick_us:.0f} µs** · rate **{rate_hz:.0f} Hz**",
            ]
        )
        if len(history) >= 2:
            self.plot.data = history.arrays()


def _add_inputs(gui: viser.GuiApi, s: Settings) -> dict[str, Any]:
    """One input per field of ``s``, showing its value."""
    return {
        "backend": gui.add_dropdown("backend", backends.available(), initial_value=s.backend),
        "limit_mode": gui.add_dropdown("limit mode", LIMIT_MODES, initial_value=s.limit_mode),
        "schedule": gui.add_dropdown("damping schedule", SCHEDULES, initial_value=s.schedule),
        "damping": gui.add_slider(
            "damping λ",
            0.0,
            DAMPING_MAX,
            0.001,
            float(min(s.damping, DAMPING_MAX)),
            hint="λ (constant) or λ_max (adaptive), task units per rad/s",
        ),
        "threshold": gui.add_number(
            "w₀ / ε",
            float(s.threshold),
            step=0.001,
            hint="where adaptive damping starts: w₀ (manipulability) or ε (σ_min), > 0",
        ),
        "gain": gui.add_number("gain K (1/s)", float(s.gain), step=0.5),
        "position_cost": gui.add_number("position cost (1/m)", float(s.position_cost), step=0.1),
        "orientation_cost": gui.add_number(
            "orientation cost (1/rad)", float(s.orientation_cost), step=0.1
        ),
    }


def _add_plot(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """The live plot: error (mm, left axis) and max |q̇|/limit (right axis) over the
    last seconds."""
    return gui.add_uplot(
        (_EMPTY, _EMPTY, _EMPTY),
        (
            viser.uplot.Series(label="t (s)"),
            viser.uplot.Series(label="error (mm)", stroke="#d9480f", width=2, scale="mm"),
            viser.uplot.Series(label="max |q̇|/limit", stroke="#1971c2", width=2, scale="ratio"),
        ),
        scales={"x": {"time": False}, "mm": {"auto": True}, "ratio": {"range": (0.0, 1.1)}},
        axes=({}, {"scale": "mm"}, {"scale": "ratio", "side": 1}),
        aspect=1.6,
    )
