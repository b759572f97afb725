"""A structured-light depth sensor, not a z-buffer: the noise every observation the method sees has.

The model (parameters in ``DepthNoise``; sources beside each) acts on a rendered depth image:

1. **Axial noise** grows with depth squared and with the surface's incidence angle theta
   (Nguyen, Izadi, Lovell 2012, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction
   and Tracking", 3DIMPVT): sigma_z(z, theta) = a + b (z - z0)^2 + c / sqrt(z) theta^2 / (pi/2 - theta)^2
   with a = 1.2 mm, b = 1.9 mm/m^2, z0 = 0.4 m, c = 0.1 mm m^0.5 (their fit, theta in radians).
   Their fit covers theta up to about 70 deg and diverges at 90 deg (0.8 m at 89 deg), so theta
   is capped at ``grazing_start_deg`` here; steeper pixels are the dropouts' business (3.).
2. **Lateral jitter**: each pixel reads the depth of a neighbour displaced by N(0, 0.8 px)
   in u and v (Nguyen et al.: 0.8-1 px lateral sigma), so edges wander as they do on a sensor.
3. **Dropouts**: no return (depth 0) where the surface is seen at a grazing angle (theta >
   75 deg: probability rising to 1 at 90 deg) and, with ``edge_dropout``, on depth edges (a
   jump over ``edge_jump_m`` to a neighbour), where a structured-light pattern breaks up
   (Khoshelham and Elberink 2012, "Accuracy and Resolution of Kinect Depth Data", Sensors).
4. **Quantisation** of disparity: depth steps of z^2 / (f b) / 8 (a 1/8-pixel disparity
   step, f = 580 px, baseline b = 7.5 cm; Khoshelham and Elberink: ~1.5 mm at 0.7 m).

Normals for the incidence angle come from the depth image itself (the sensor has nothing
else). ``--clean-depth`` (PipelineParams.clean_depth) turns the model off for debugging.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


@dataclass(frozen=True)
class DepthNoise:
    axial_a_m: float = 0.0012          # Nguyen et al. 2012
    axial_b_m: float = 0.0019          # per (m - z0)^2
    axial_z0_m: float = 0.4
    axial_angle_m: float = 0.0001      # times theta^2 / (pi/2 - theta)^2 / sqrt(z)
    lateral_px: float = 0.8            # Nguyen et al. 2012: 0.8-1 px
    grazing_start_deg: float = 75.0    # dropout probability 0 here, 1 at 90 deg
    edge_dropout: float = 0.5          # probability of no return on a depth edge
    edge_jump_m: float = 0.02
    focal_px: float = 580.0            # Kinect v1 IR camera (Khoshelham and Elberink 2012)
    baseline_m: float = 0.075
    subpixel: float = 8.0              # disparity resolution 1/8 px

    def __post_init__(self):
        for name in ("axial_a_m", "axial_b_m", "axial_angle_m", "lateral_px", "edge_jump_m"):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise InvalidInputError(f"depth noise {name}={getattr(self, name)!r} must be a number >= 0")
        if not 0.0 <= self.edge_dropout <= 1.0 or not 0.0 < self.grazing_start_deg < 90.0:
            raise InvalidInputError("depth noise: edge_dropout must lie in [0, 1] and grazing_start_deg in (0, 90)")


    def scaled(self, factor: float) -> "DepthNoise":
        """The model with its axial noise and lateral jitter times ``factor`` (Fig. 2c's noise
        levels; dropouts and quantisation stay the sensor's own)."""
        if not np.isfinite(factor) or factor < 0:
            raise InvalidInputError(f"depth noise scale {factor!r} must be a number >= 0")
        return replace(self, axial_a_m=self.axial_a_m * factor, axial_b_m=self.axial_b_m * factor,
                       axial_angle_m=self.axial_angle_m * factor, lateral_px=self.lateral_px * factor)


SENSOR = DepthNoise()


def incidence_angles(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """(H, W) angle between each pixel's viewing ray and its surface normal (from the depth
    image's neighbours), radians; NaN where a neighbour has no depth."""
    h, w = depth.shape
    v, u = np.mgrid[:h, :w].astype(np.float64)
    z = depth.astype(np.float64)
    pts = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=-1)
    pts[z <= 0] = np.nan
    du = np.full_like(pts, np.nan)
    dv = np.full_like(pts, np.nan)
    du[:, 1:-1] = pts[:, 2:] - pts[:, :-2]
    dv[1:-1] = pts[2:] - pts[:-2]
    normal = np.cross(du, dv)
    ray = pts / np.linalg.norm(pts, axis=-1, keepdims=True)
    cos = np.abs(np.sum(normal * ray, axis=-1)) / np.linalg.norm(normal, axis=-1)
    return np.arccos(np.clip(cos, 0.0, 1.0))


def apply_depth_noise(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float, rng: np.random.Generator,
                      model: DepthNoise = SENSOR) -> np.ndarray:
    """The depth image (H, W) float32 metres, 0 = no return, as the sensor would report it."""
    z = np.asarray(depth, dtype=np.float64)
    if z.ndim != 2:
        raise InvalidInputError(f"depth must be an (H, W) image, got shape {z.shape}")
    h, w = z.shape
    valid = np.isfinite(z) & (z > 0)
    z = np.where(valid, z, 0.0)
    theta = incidence_angles(z, fx, fy, cx, cy)
    # 2. lateral jitter: read a neighbour's depth
    v, u = np.mgrid[:h, :w]
    if model.lateral_px > 0:
        su = np.clip(np.rint(u + rng.normal(0, model.lateral_px, (h, w))), 0, w - 1).astype(np.int64)
        sv = np.clip(np.rint(v + rng.normal(0, model.lateral_px, (h, w))), 0, h - 1).astype(np.int64)
        z, theta, valid = z[sv, su], theta[sv, su], valid[sv, su]
    # 1. axial noise (the angle term capped where the fit ends and the dropouts begin)
    start = np.radians(model.grazing_start_deg)
    t = np.nan_to_num(np.minimum(theta, start), nan=0.0)
    sigma = (model.axial_a_m + model.axial_b_m * (z - model.axial_z0_m) ** 2
             + model.axial_angle_m / np.sqrt(np.maximum(z, 1e-3)) * t ** 2 / (np.pi / 2 - t) ** 2)
    noisy = z + rng.normal(0.0, 1.0, (h, w)) * sigma
    # 3. dropouts: grazing angles and depth edges
    # no normal (an image border, a neighbour without return): the edge rule below decides
    grazing = np.clip((np.nan_to_num(theta, nan=0.0) - start) / (np.pi / 2 - start), 0.0, 1.0)
    drop = rng.random((h, w)) < grazing
    if model.edge_dropout > 0:
        jump = np.zeros((h, w), bool)
        dz_u = np.abs(np.diff(z, axis=1)) > model.edge_jump_m
        dz_v = np.abs(np.diff(z, axis=0)) > model.edge_jump_m
        jump[:, 1:] |= dz_u
        jump[:, :-1] |= dz_u
        jump[1:] |= dz_v
        jump[:-1] |= dz_v
        drop |= jump & (rng.random((h, w)) < model.edge_dropout)
    # 4. disparity quantisation: disparity d = f b / z in 1/subpixel px steps
    fb = model.focal_px * model.baseline_m
    with np.errstate(divide="ignore"):
        disparity = np.where(noisy > 0, fb / noisy, 0.0)
        step = np.rint(disparity * model.subpixel) / model.subpixel
        out = np.where(step > 0, fb / np.maximum(step, 1e-12), 0.0)
    out[~valid | drop | (noisy <= 0)] = 0.0
    return out.astype(np.float32)
