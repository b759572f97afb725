import itertools

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.scene import (BACKGROUND_ID, TABLE_ID, TableSpec, build_scene, footprint_radius,
                                             part_colors, place_on_table, upright_pose)
from support.toys import toy_box, toy_mug


def test_scene_tags_every_part_geom_with_its_object_and_part():
    objs = [toy_mug(), toy_box(), toy_mug(name="toy/mug2")]
    scene = build_scene(objs, place_on_table(objs, seed=1))
    assert scene.object_names == ("toy/mug", "toy/box", "toy/mug2")
    for k in range(3):
        assert sorted(scene.geom_part[scene.geom_object == k].tolist()) == [0, 1]
    assert (scene.geom_object == TABLE_ID).sum() == 5          # top and four legs
    assert (scene.geom_object == BACKGROUND_ID).sum() == 1     # the floor
    assert (scene.geom_part[scene.geom_object < 0] == -1).all()


def test_scene_rejects_bad_poses_and_colours():
    objs = [toy_mug()]
    with pytest.raises(InvalidInputError, match="expected 1 object poses"):
        build_scene(objs, np.eye(4)[None].repeat(2, axis=0))
    bad = np.eye(4)
    bad[:3, :3] *= 2
    with pytest.raises(InvalidInputError, match="not a finite rigid"):
        build_scene(objs, bad[None])
    with pytest.raises(InvalidInputError, match="RGBA"):
        build_scene(objs, np.eye(4)[None], rgba=[(2.0, 0, 0, 1)])
    with pytest.raises(InvalidInputError, match="ObjectModel"):
        build_scene(["mug"], np.eye(4)[None])


def test_part_tints_differ_but_keep_the_base_colour_first():
    c = part_colors((0.2, 0.5, 0.8, 1.0), 4)
    np.testing.assert_allclose(c[0], (0.2, 0.5, 0.8, 1.0))
    assert len({tuple(row) for row in c.round(6)}) == 4
    assert ((c >= 0) & (c <= 1)).all()


def test_place_on_table_rests_objects_upright_without_overlap():
    objs = [toy_mug(), toy_box(), toy_mug(0.05), toy_box((0.1, 0.1, 0.05)), toy_mug(0.03)]
    radii = [footprint_radius(o) for o in objs]
    for seed in range(10):
        poses = place_on_table(objs, seed=seed, gap=0.01)
        assert len(poses) == 5
        for T in poses:
            np.testing.assert_allclose(T[:3, 2], [0, 0, 1], atol=1e-12)   # upright: z axis kept
            assert T[2, 3] == 0.0                                          # resting on the top
            assert abs(T[0, 3]) < 0.6 and abs(T[1, 3]) < 0.4               # on the table
        for i, j in itertools.combinations(range(5), 2):
            gap = np.linalg.norm(poses[i][:2, 3] - poses[j][:2, 3]) - radii[i] - radii[j]
            assert gap >= 0.01 - 1e-9
            # the meshes themselves (not just their circles) stay apart
            wi = objs[i].mesh.vertices @ poses[i][:3, :3].T + poses[i][:3, 3]
            wj = objs[j].mesh.vertices @ poses[j][:3, :3].T + poses[j][:3, 3]
            assert np.linalg.norm(wi[:, None, :2] - wj[None, :, :2], axis=2).min() > 0.009


def test_placement_is_seeded():
    objs = [toy_mug(), toy_box()]
    a, b = place_on_table(objs, seed=4), place_on_table(objs, seed=4)
    c = place_on_table(objs, seed=5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))
    yaw = np.arctan2(a[0][1, 0], a[0][0, 0])
    np.testing.assert_allclose(upright_pose(a[0][0, 3], a[0][1, 3], yaw), a[0], atol=1e-12)


def test_placement_reports_what_cannot_fit():
    with pytest.raises(InvalidInputError, match="does not fit") as e:
        place_on_table([toy_box((1.0, 1.0, 0.1))], seed=0)
    assert "TableSpec" in e.value.hint
    with pytest.raises(InvalidInputError, match="without overlap"):
        place_on_table([toy_box((0.2, 0.2, 0.1)) for _ in range(12)], seed=0, table=TableSpec(size=(0.6, 0.6)))
