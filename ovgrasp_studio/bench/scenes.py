"""What the real and clutter suites put on the table (bench/suite.py builds their trials).

- ``real_objects``: the packaged real meshes that are installed (objects/packaged.py), then the
  objects of the run's ``--mesh-dir`` (bench/mesh_dir.py), each with its labelled parts.
- ``clutter_scene``: the objects of one clutter trial, the asked one first, and the relation
  that tells it apart when a second instance of its category stands there too. Drawn from the
  trial's seed; a scene whose objects do not fit on the table loses distractors from the end
  until they do (place_on_table's rule), so every trial is a scene that can be observed.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

# the relation that tells two instances of the asked category apart, and the word it is asked with
RELATION_WORDS = {"left": "leftmost", "right": "rightmost", "nearest": "nearest", "largest": "biggest",
                  "smallest": "smallest"}
RELATIONS = tuple(RELATION_WORDS)


@dataclass(frozen=True)
class RealObject:
    name: str                     # "packaged/pybullet_mug" or "user/<folder>"
    category: str
    parts: tuple[str, ...]
    mesh: dict | None = None      # a user mesh: Source.mesh's arguments {"path", "parts", "scale"}

    @property
    def slug(self) -> str:
        return self.name.replace("/", "-")


def real_objects(config) -> list[RealObject]:
    """The real suite's objects: packaged ones (of the given categories, when some are given),
    then every object of ``config.mesh_dir``."""
    from ovgrasp_studio.bench.mesh_dir import read_mesh_dir
    from ovgrasp_studio.objects.packaged import available

    out = [RealObject(spec.name, spec.category, tuple(spec.parts)) for spec in available()
           if not config.categories or spec.category in config.categories]
    if config.mesh_dir:
        out += [RealObject(f"user/{m.name}", m.category, tuple(m.parts), m.source_args()) for m in
                read_mesh_dir(config.mesh_dir)]
    if not out:
        raise InvalidInputError("the real suite has no object: no packaged mesh is installed"
                                + (f" of the categories {', '.join(config.categories)}" if config.categories else ""),
                                hint="install robosuite and pybullet (make install), or pass --mesh-dir")
    return out


def _fits(names: list[str]) -> bool:
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.perception.scene import place_on_table

    try:
        place_on_table([load_object(n) for n in names], seed=0)
    except InvalidInputError:
        return False
    return True


def clutter_scene(config, category: str, i: int, pool) -> tuple[tuple[str, ...], str | None]:
    """(scene, relation) of the category's i-th clutter trial: 2-4 objects (2 + i mod 3); in every
    second group of three trials a second instance of the category stands there (and a relation
    is asked), the rest are of other seen categories, drawn by the trial's seed. ``pool``: a
    category's instances in the run's split."""
    from ovgrasp_studio.bench.suite import _library_categories, category_suite

    instances = pool(category)
    target = instances[i % len(instances)]
    rng = np.random.default_rng([config.seed + i, 7_013, zlib.crc32(category.encode())])
    count = 2 + i % 3
    twin = (i // 3) % 2 == 1 and len(instances) > 1
    others = [c for c in _library_categories() if c != category and category_suite(c) == "seen"]
    picked = [str(c) for c in rng.choice(others, size=min(count - 1 - twin, len(others)), replace=False)]
    distractors = [str(rng.choice(pool(c))) for c in picked]
    relation = None
    if twin:
        distractors.insert(0, str(rng.choice([n for n in instances if n != target])))
        relation = RELATIONS[int(rng.integers(len(RELATIONS)))]
    scene = [target, *distractors]
    while len(scene) > 1 and not _fits(scene):
        scene.pop()
    if relation is not None and len(scene) < 2:
        relation = None                      # the namesake did not fit either: ask by name alone
    return tuple(scene), relation
