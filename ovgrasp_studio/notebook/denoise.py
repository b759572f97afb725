"""A denoise_step slider: moves the viewer's timeline and says how far the K candidates are
from where they end (the diffusion trajectory stored by the generate stage)."""

from __future__ import annotations

import ipywidgets as W
import numpy as np

from ovgrasp_studio.lie.so3 import geodesic_angle
from ovgrasp_studio.notebook.html import definition_list


def convergence(trajectory: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per step: mean translation (m) and mean rotation angle (rad) from each candidate's final pose."""
    traj = np.asarray(trajectory, np.float64)                       # (T + 1, K, 4, 4)
    final = traj[-1]
    dist = np.linalg.norm(traj[:, :, :3, 3] - final[None, :, :3, 3], axis=-1).mean(axis=1)
    rot = traj[:, :, :3, :3]
    angle = geodesic_angle(rot.reshape(-1, 3, 3), np.broadcast_to(final[None, :, :3, :3], rot.shape).reshape(-1, 3, 3))
    angle = angle.reshape(rot.shape[:2]).mean(axis=1)
    return dist, angle


class DenoiseStepper:
    """Slider over denoise_step 0..T (0: noise, T: the final candidates)."""

    def __init__(self, trajectory: dict, viewer=None):
        self.viewer = viewer
        poses = np.asarray(trajectory["trajectory"])
        self.steps = poses.shape[0] - 1
        self.dist, self.angle = convergence(poses)
        self.sigma_t = np.asarray(trajectory.get("sigma_t", np.full(self.steps + 1, np.nan)), np.float64)
        self.sigma_r = np.asarray(trajectory.get("sigma_r", np.full(self.steps + 1, np.nan)), np.float64)
        kept = trajectory.get("kept")
        self.kept = int(np.asarray(kept).sum()) if kept is not None else poses.shape[1]
        self.k = poses.shape[1]
        self.slider = W.IntSlider(value=self.steps, min=0, max=self.steps, description="denoise_step",
                                  style={"description_width": "90px"}, layout=W.Layout(width="420px"))
        self.readout = W.HTML()
        self.slider.observe(lambda change: self.show(change["new"]), names="value")
        self.widget = W.VBox([self.slider, self.readout])
        self.show(self.steps)

    def show(self, step: int) -> None:
        step = int(step)
        self.readout.value = definition_list([
            ("step", f"{step} of {self.steps}" + (" (prior sample)" if step == 0 else
                                                 " (final candidates)" if step == self.steps else "")),
            ("σ_t, σ_r", f"{self.sigma_t[step]:.4f}, {self.sigma_r[step]:.4f}"),
            ("mean distance to final", f"{self.dist[step] * 100:.2f} cm, {np.degrees(self.angle[step]):.1f}°"),
            ("candidates", f"K = {self.k}, {self.kept} kept by the collision filter"),
        ])
        if self.viewer is not None:
            self.viewer.set_step(step)
