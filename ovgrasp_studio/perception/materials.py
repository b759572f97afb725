"""Label-free appearance: each instance gets materials drawn from a realistic palette.

The renderer used to shade every part of an object in its own tint of one palette colour, so
SAM and the scorer saw the part labels in the image (a mug's handle 30 % lighter than its
body). Real objects are not coloured by part. Now each instance draws, from a generator
seeded by its name, one material (ceramic, steel, wood, plastic, glass-like, rubber) for the
whole object; with probability ``MIXED_PROBABILITY`` its plan is mixed, and then every part
independently keeps the base material or draws its own. Which parts differ is random, never
tied to the part's name: a knife may have a black handle, a steel one, or a wooden blade.

``appearance="oracle_tints"`` (scene.build_scene) keeps the old part-coded tints for
debugging; it feeds ground truth to the method and is named an oracle wherever it shows.
"""

from __future__ import annotations

import colorsys
import zlib
from dataclasses import dataclass

import numpy as np

APPEARANCES = ("materials", "oracle_tints")
MIXED_PROBABILITY = 0.35          # an instance whose parts may differ (e.g. a wooden handle on steel)
PART_OWN_PROBABILITY = 0.5        # in a mixed plan: a part draws its own material


@dataclass(frozen=True)
class Material:
    family: str
    rgba: tuple[float, float, float, float]
    specular: float
    shininess: float
    reflectance: float = 0.0


def _hsv(h: float, s: float, v: float) -> tuple[float, float, float]:
    return tuple(float(c) for c in colorsys.hsv_to_rgb(h % 1.0, s, v))


# family -> (weight, draw(rng) -> Material). Colour ranges: glazed ceramics (white, cream,
# pastel, deep glaze), brushed and polished steel, light to dark woods, saturated plastics,
# tinted glass (see-through), black or grey rubber.
def _ceramic(rng):
    if rng.random() < 0.45:
        rgb = _hsv(rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.12), rng.uniform(0.85, 0.97))
    else:
        rgb = _hsv(rng.random(), rng.uniform(0.2, 0.6), rng.uniform(0.45, 0.9))
    return Material("ceramic", (*rgb, 1.0), specular=0.5, shininess=0.7)


def _steel(rng):
    g = rng.uniform(0.5, 0.8)
    return Material("steel", (g, g, g * rng.uniform(1.0, 1.05), 1.0), specular=0.9, shininess=0.9,
                    reflectance=rng.uniform(0.05, 0.25))


def _wood(rng):
    rgb = _hsv(rng.uniform(0.05, 0.1), rng.uniform(0.4, 0.7), rng.uniform(0.3, 0.75))
    return Material("wood", (*rgb, 1.0), specular=0.1, shininess=0.2)


def _plastic(rng):
    rgb = _hsv(rng.random(), rng.uniform(0.45, 0.95), rng.uniform(0.35, 0.95))
    return Material("plastic", (*rgb, 1.0), specular=0.35, shininess=0.45)


def _glass(rng):
    rgb = _hsv(rng.uniform(0.3, 0.6), rng.uniform(0.05, 0.3), rng.uniform(0.75, 0.95))
    return Material("glass", (*rgb, rng.uniform(0.5, 0.7)), specular=0.9, shininess=0.95, reflectance=0.1)


def _rubber(rng):
    g = rng.uniform(0.06, 0.3)
    return Material("rubber", (g, g, g, 1.0), specular=0.05, shininess=0.1)


FAMILIES = {"ceramic": (0.22, _ceramic), "steel": (0.2, _steel), "wood": (0.16, _wood),
            "plastic": (0.26, _plastic), "glass": (0.06, _glass), "rubber": (0.1, _rubber)}


def draw_material(rng: np.random.Generator) -> Material:
    names = list(FAMILIES)
    weights = np.array([FAMILIES[n][0] for n in names])
    return FAMILIES[names[int(rng.choice(len(names), p=weights / weights.sum()))]][1](rng)


def instance_seed(name: str, salt: int = 0) -> int:
    """A stable seed from an instance's name (the same object looks the same in every run)."""
    return zlib.crc32(f"{name}|{salt}".encode())


def material_plan(name: str, n_parts: int, salt: int = 0) -> list[Material]:
    """One Material per part of instance ``name``: one for all, or (a mixed plan) some parts their own."""
    rng = np.random.default_rng(instance_seed(name, salt))
    base = draw_material(rng)
    if n_parts < 2 or rng.random() >= MIXED_PROBABILITY:
        return [base] * n_parts
    plan = [draw_material(rng) if rng.random() < PART_OWN_PROBABILITY else base for _ in range(n_parts)]
    return plan
