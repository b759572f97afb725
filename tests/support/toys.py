"""Small part-labelled objects for the perception tests (no library needed), plus a sanity test.

Object frame as ObjectModel documents: lowest vertex at z = 0, x/y centred on the bounding box.
"""

import numpy as np
import trimesh

from ovgrasp_studio.objects.model import ObjectModel


def _to_object_frame(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def toy_mug(radius=0.04, height=0.1, name="toy/mug") -> ObjectModel:
    """A cylinder 'body' with a box 'handle' on its +x side."""
    body = trimesh.creation.cylinder(radius=radius, height=height, sections=48)
    body.apply_translation([0, 0, height / 2])
    handle = trimesh.creation.box((0.015, 0.02, 0.6 * height))
    handle.apply_translation([radius + 0.0075, 0, height / 2])
    mesh = _to_object_frame(trimesh.util.concatenate([body, handle]))
    face_part = np.r_[np.zeros(len(body.faces)), np.ones(len(handle.faces))].astype(np.int32)
    return ObjectModel(name, "mug", mesh, face_part, ("body", "handle"))


def toy_box(size=(0.06, 0.1, 0.15), name="toy/box") -> ObjectModel:
    """A box whose top face is the 'lid' part."""
    mesh = _to_object_frame(trimesh.creation.box(size))
    top = mesh.face_normals[:, 2] > 0.9
    return ObjectModel(name, "box", mesh, top.astype(np.int32), ("body", "lid"))
