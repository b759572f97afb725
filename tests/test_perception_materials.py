"""Label-free appearance: materials drawn per instance, never tied to which part is which."""

from __future__ import annotations

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.materials import FAMILIES, MIXED_PROBABILITY, material_plan
from ovgrasp_studio.perception.observe import observe
from support.toys import toy_mug


def test_a_plan_is_the_instances_own_and_reproducible():
    assert material_plan("mug/003", 3) == material_plan("mug/003", 3)
    plans = {tuple(m.rgba for m in material_plan(f"mug/{i:03d}", 3)) for i in range(40)}
    assert len(plans) > 30                                   # instances look different


def test_mixed_plans_are_rare_and_pick_parts_at_random():
    plans = [material_plan(f"knife/{i:03d}", 2) for i in range(400)]
    mixed = [p for p in plans if p[0] != p[1]]
    assert abs(len(mixed) / len(plans) - MIXED_PROBABILITY / 2) < 0.08   # a mixed plan differs in ~half
    three = [material_plan(f"mug/{i:03d}", 3) for i in range(600)]
    differs = np.array([[m != p[0] for m in p] for p in three])[:, 1:].mean(axis=0)
    assert abs(differs[0] - differs[1]) < 0.05                # part 1 no likelier to differ than part 2
    families = {m.family for p in plans for m in p}
    assert families == set(FAMILIES)


def test_the_image_carries_no_part_labels_unless_the_oracle_is_asked():
    # a toy whose plan is one material for all parts (most plans are: see MIXED_PROBABILITY)
    name = next(f"toy/mug{i}" for i in range(100) if len({m.rgba for m in material_plan(f"toy/mug{i}", 2)}) == 1)
    mug = toy_mug(name=name)

    def part_contrast(appearance: str) -> float:
        obs = observe([mug], seed=0, n_points=None, appearance=appearance, shadows=False)
        px = obs.part_segmentation
        means = [obs.rgb[(px == p) & (obs.segmentation == 0)].mean(axis=0) for p in range(len(mug.part_names))]
        return float(np.abs(means[0] - means[1]).max())

    assert part_contrast("oracle_tints") > 3 * part_contrast("materials")
    with pytest.raises(InvalidInputError, match="appearance"):
        observe([mug], seed=0, appearance="painted")
