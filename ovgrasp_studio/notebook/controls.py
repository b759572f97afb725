"""The four ranking sliders (tau_s, delta, r_grip, w_sem), ranged from the sessions they tune.

tau_s lives on the scorer's scale (S(p) takes one value per view), so its range comes from the
sessions' own S(p) levels; delta and r_grip are metres within RankingParams' limits; w_sem is
in [0, 1] and w_geo = 1 − w_sem is shown beside it, never set.
"""

from __future__ import annotations

import ipywidgets as W
import numpy as np

from ovgrasp_studio.ranking import R_GRIP_MAX, RankingParams

STYLE = {"description_width": "90px"}
LAYOUT = W.Layout(width="420px")


def tau_range(levels: list[np.ndarray], current: float) -> tuple[float, float, float]:
    """(min, max, step) that spans every session's S(p) levels and the current tau_s."""
    values = np.concatenate([np.asarray(lv, np.float64) for lv in levels] + [np.array([current])])
    lo, hi = float(values.min()), float(values.max())
    span = max(hi - lo, 0.05)
    lo, hi = lo - 0.1 * span, hi + 0.1 * span
    step = float(10 ** np.floor(np.log10(span / 200)))
    return round(lo / step) * step - step, round(hi / step) * step + step, step


class RankingSliders:
    """Four sliders; ``params`` is their RankingParams; ``on_change(fn)`` calls fn(params)."""

    def __init__(self, initial: RankingParams, levels: list[np.ndarray], continuous: bool = True):
        lo, hi, step = tau_range(levels, initial.tau_s)
        self.tau_s = W.FloatSlider(value=initial.tau_s, min=lo, max=hi, step=step, description="tau_s",
                                   readout_format=".3f", continuous_update=continuous, style=STYLE, layout=LAYOUT)
        self.delta = W.FloatSlider(value=initial.delta, min=0.001, max=0.10, step=0.001, description="delta (m)",
                                   readout_format=".3f", continuous_update=continuous, style=STYLE, layout=LAYOUT)
        self.r_grip = W.FloatSlider(value=initial.r_grip, min=0.005, max=R_GRIP_MAX, step=0.001,
                                    description="r_grip (m)", readout_format=".3f", continuous_update=continuous,
                                    style=STYLE, layout=LAYOUT)
        self.w_sem = W.FloatSlider(value=initial.w_sem, min=0.0, max=1.0, step=0.01, description="w_sem",
                                   readout_format=".2f", continuous_update=continuous, style=STYLE, layout=LAYOUT)
        self.w_geo = W.HTML()
        self._callbacks = []
        for s in self.sliders.values():
            s.observe(self._changed, names="value")
        self._show_w_geo()
        self.widget = W.VBox([self.tau_s, self.delta, self.r_grip, W.HBox([self.w_sem, self.w_geo])])

    @property
    def sliders(self) -> dict[str, W.FloatSlider]:
        return {"tau_s": self.tau_s, "delta": self.delta, "r_grip": self.r_grip, "w_sem": self.w_sem}

    @property
    def params(self) -> RankingParams:
        # A browser sends min + k·step in floating point (0.030000000000000002): metres are
        # rounded back to the µm so r_grip lands on the engine's 1 mm grid (pipeline.whatif).
        return RankingParams(tau_s=float(self.tau_s.value), delta=round(float(self.delta.value), 6),
                             r_grip=round(float(self.r_grip.value), 6), w_sem=float(self.w_sem.value))

    def set(self, params: RankingParams) -> None:
        """Move every slider at once (fires one change per slider that moves)."""
        for name, value in params.to_dict().items():
            self.sliders[name].value = value

    def on_change(self, callback) -> None:
        self._callbacks.append(callback)

    def _show_w_geo(self) -> None:
        self.w_geo.value = f"<span style='font-family:monospace'>w_geo = {1 - self.w_sem.value:.2f}</span>"

    def _changed(self, _change) -> None:
        self._show_w_geo()
        params = self.params
        for callback in self._callbacks:
            callback(params)
