"""Lie-group math for grasp poses: SO(3)/SE(3) and IGSO(3), pure functions without I/O.

Modules come in numpy/torch pairs with the same function names and conventions:
``so3``/``so3_torch``, ``se3``/``se3_torch``, ``igso3``/``igso3_torch``; ``IGSO3Table`` serves both.

Conventions: rotation matrices act on column vectors; a rotation vector is axis·angle and ``log``
returns angles in [0, π]; poses are 4×4 homogeneous matrices; noise and steps act on the *right*
(body frame): R_noisy = R · exp(v). σ for IGSO(3) is FrameDiff's: Brownian motion time σ².
"""

from ovgrasp_studio.lie import igso3, igso3_torch, se3, se3_torch, so3, so3_torch
from ovgrasp_studio.lie.igso3_table import IGSO3Table

__all__ = ["IGSO3Table", "igso3", "igso3_torch", "se3", "se3_torch", "so3", "so3_torch"]
