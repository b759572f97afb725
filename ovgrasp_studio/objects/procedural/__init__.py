"""Procedural part-labelled object categories: one module per category, one registry here."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.objects.procedural import bottle, bowl, box, hammer, knife, mug, pan, scissors, spatula, tshape
from ovgrasp_studio.objects.procedural import (axe, dumbbell, flashlight, fork, ladle, paintbrush, rolling_pin,
                                              screwdriver, spoon, toothbrush, wrench)
from ovgrasp_studio.objects.procedural import (bucket, kettle, pitcher, pot, saucepan, spray_bottle, teapot, tumbler,
                                               vase, watering_can, wineglass)
from ovgrasp_studio.objects.procedural.assemble import object_frame_offset, union_with_labels
from ovgrasp_studio.objects.procedural.spec import N_INSTANCES, CategorySpec, instance_rng, split_of

_MODULES = (bottle, bowl, box, mug, hammer, scissors, tshape, pan, spatula, knife)
_MODULES += (screwdriver, wrench, spoon, fork, ladle, toothbrush, paintbrush, flashlight, dumbbell, rolling_pin, axe)
_MODULES += (kettle, teapot, pitcher, pot, saucepan, tumbler, wineglass, vase, watering_can, bucket, spray_bottle)
SPECS: dict[str, CategorySpec] = {m.SPEC.name: m.SPEC for m in _MODULES}


def build_instance(category: str, index: int) -> ObjectModel:
    """Build ``category/NNN`` from its seed: deterministic, a few tens of milliseconds."""
    spec = SPECS[category]
    if not 0 <= index < N_INSTANCES:
        raise InvalidInputError(f"instance {index} of {category!r} is out of range",
                                hint=f"instances are 000-{N_INSTANCES - 1:03d}")
    built = spec.build(instance_rng(category, index))
    mesh, face_part = union_with_labels(built.parts, spec.parts)
    offset = object_frame_offset(mesh.vertices)
    mesh.apply_translation(offset)
    anchors = {k: (np.asarray(v) + offset).round(9).tolist() for k, v in built.anchors.items()}
    return ObjectModel(
        name=f"{category}/{index:03d}",
        category=category,
        mesh=mesh,
        face_part=face_part,
        part_names=spec.parts,
        mass=float(mesh.volume * spec.density),
        friction=spec.friction,
        split=split_of(index),
        source="procedural",
        meta={
            "display_name": spec.display_name,
            "density": spec.density,
            "dims": {k: round(float(v), 6) for k, v in built.dims.items()},
            "anchors": anchors,
            "watertight": bool(mesh.is_watertight),
        },
    )


__all__ = ["SPECS", "N_INSTANCES", "build_instance", "split_of"]
