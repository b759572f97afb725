"""What a procedural category is: its parts, material, and a seeded builder.

Instance ``category/NNN`` is built from a random generator seeded by (category, NNN) only,
so a name always gives the same mesh. The splits (train 000-019, validation 020-039, test
040-059) and the held-out categories are declared in ``objects/splits.py``.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.splits import N_INSTANCES, split_of  # noqa: F401  (re-exported)


def instance_rng(category: str, index: int) -> np.random.Generator:
    # crc32, not hash(): Python salts str hashes per process.
    return np.random.default_rng(np.random.SeedSequence([zlib.crc32(category.encode()), index]))


@dataclass
class Built:
    """A builder's output: part solids (may overlap), size parameters, and named points.

    ``anchors`` are points in the builder's frame (e.g. the centre of a mug's handle hole);
    assembly moves them into the object frame along with the mesh.
    """

    parts: list[tuple[str, m3.Manifold]]
    dims: dict[str, float]
    anchors: dict[str, tuple[float, float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class CategorySpec:
    name: str
    display_name: str
    parts: tuple[str, ...]
    density: float                                # kg/m^3, one per object
    friction: float                               # MuJoCo sliding friction
    build: Callable[[np.random.Generator], Built]
    description: str = ""


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)
