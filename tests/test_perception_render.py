import importlib.util
import os
import subprocess
import sys
import textwrap

import numpy as np
import open3d as o3d
import pytest

from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.perception.backproject import backproject, depth_to_points
from ovgrasp_studio.perception.camera import Camera, Intrinsics, default_view
from ovgrasp_studio.perception.render import SceneRenderer, render_views
from ovgrasp_studio.perception.scene import BACKGROUND_ID, TABLE_ID, build_scene, place_on_table
from support.toys import toy_box, toy_mug

SIZE = (320, 240)


@pytest.fixture(scope="module")
def scene():
    objs = [toy_mug(), toy_box()]
    return build_scene(objs, place_on_table(objs, seed=2))


@pytest.fixture(scope="module")
def frames(scene):
    target = scene.poses[:, :3, 3].mean(axis=0) + [0, 0, 0.05]
    general = Intrinsics(fx=300.0, fy=310.0, cx=150.3, cy=128.9, width=SIZE[0], height=SIZE[1])
    cams = [default_view(target, radius=0.2, intrinsics=Intrinsics.from_fov(width=SIZE[0], height=SIZE[1])),
            Camera.look_at([0.5, 0.3, 0.45], target, intrinsics=general)]
    return render_views(scene, cams)


def surface_distance_and_face(obj, pose, points_world):
    """Distance to the mesh and nearest face, both in the object frame (open3d, no GL)."""
    inv = np.linalg.inv(pose)
    local = (points_world.astype(np.float64) @ inv[:3, :3].T + inv[:3, 3]).astype(np.float32)
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(np.asarray(obj.mesh.vertices, np.float32)),
                     o3d.core.Tensor(np.asarray(obj.mesh.faces, np.uint32)))
    q = o3d.core.Tensor(local)
    return rc.compute_distance(q).numpy(), rc.compute_closest_points(q)["primitive_ids"].numpy()


def test_render_is_not_blank(frames):
    for f in frames:
        H, W = SIZE[1], SIZE[0]
        assert f.rgb.shape == (H, W, 3) and f.rgb.dtype == np.uint8
        assert f.depth.shape == (H, W) and f.depth.dtype == np.float32
        ids, counts = np.unique(f.segmentation, return_counts=True)
        seen = dict(zip(ids.tolist(), counts.tolist()))
        assert seen.get(0, 0) > 300 and seen.get(1, 0) > 300 and seen.get(TABLE_ID, 0) > 1000
        assert f.rgb.std() > 10
        obj = f.segmentation >= 0
        assert np.all((f.depth[obj] > 0.2) & (f.depth[obj] < 1.5))
        # the objects are not the table's colour
        assert np.abs(f.rgb[obj].mean(0) - f.rgb[f.segmentation == TABLE_ID].mean(0)).max() > 20
        assert set(np.unique(f.part_segmentation[obj])) == {0, 1}
        assert (f.part_segmentation[~obj] == -1).all()


def test_sky_has_no_depth_and_background_is_labelled():
    scene = build_scene([toy_mug()], [np.eye(4)])
    cam = Camera.look_at([0.8, 0.0, 0.3], [0.0, 0.0, 0.3], intrinsics=Intrinsics.from_fov(width=64, height=48))
    f = render_views(scene, [cam])[0]
    sky = f.depth == 0
    assert sky.any() and (f.segmentation[sky] == BACKGROUND_ID).all()


def test_backprojected_cloud_lies_on_the_mesh_surface(scene, frames):
    for f in frames:
        cloud = backproject(f)
        assert (cloud.object_id >= 0).all()
        for k, obj in enumerate(scene.objects):
            sel = cloud.object_id == k
            dist, face = surface_distance_and_face(obj, scene.poses[k], cloud.points[sel])
            assert sel.sum() > 300
            assert np.median(dist) < 1e-3, np.median(dist)        # facts.md: sub-mm
            assert np.percentile(dist, 99) < 2e-3
            # rendered part ids agree with the nearest face's part label
            agree = np.mean(obj.face_part[face] == cloud.part_id[sel])
            assert agree > 0.99, agree


def test_colors_come_from_the_rgb_image(frames):
    f = frames[0]
    cloud = backproject(f)
    pts, flat = depth_to_points(f.depth, f.camera, f.segmentation >= 0)
    np.testing.assert_array_equal(cloud.points, pts)
    np.testing.assert_array_equal(cloud.colors, f.rgb.reshape(-1, 3)[flat])


def test_keep_table_adds_the_table_plane(frames):
    f = frames[0]
    with_table = backproject(f, keep_table=True)
    table = with_table.object_id == TABLE_ID
    assert table.sum() > 1000 and (with_table.part_id[table] == -1).all()
    assert np.abs(with_table.points[table, 2]).max() < 2e-3   # table top is z = 0
    only_box = backproject(f, objects=[1])
    assert (only_box.object_id == 1).all()


def test_no_object_in_view_is_a_clear_error(scene):
    cam = Camera.look_at([0, 0, 2.0], [3.0, 3.0, -0.74], intrinsics=Intrinsics.from_fov(width=64, height=48))
    f = render_views(scene, [cam])[0]
    with pytest.raises(InvalidInputError, match="no object is visible") as e:
        backproject(f)
    assert e.value.hint


def test_render_is_deterministic_and_renderer_checks_its_inputs(scene, frames):
    cam = frames[0].camera
    with SceneRenderer(scene, SIZE) as r:
        a, b = r.render(cam), r.render(cam)
        with pytest.raises(InvalidInputError, match="image size"):
            r.render(cam.with_intrinsics(Intrinsics.from_fov(width=64, height=48)))
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.depth, frames[0].depth)
    with pytest.raises(OvgraspError, match="closed"):
        r.render(cam)


def test_larger_images_than_the_scene_was_built_for(scene):
    cam = default_view([0, 0, 0.05], intrinsics=Intrinsics.from_fov(width=800, height=600))
    f = render_views(build_scene([toy_mug()], [np.eye(4)], max_image_size=(64, 48)), [cam])[0]
    assert f.rgb.shape == (600, 800, 3) and (f.segmentation == 0).sum() > 1000


def test_missing_opengl_gives_an_actionable_error():
    # GLFW with no display cannot make a context: the error must say what to install.
    code = textwrap.dedent("""
        import numpy as np
        from ovgrasp_studio.errors import OvgraspError
        from ovgrasp_studio.perception.render import SceneRenderer
        from ovgrasp_studio.perception.scene import build_scene
        from support.toys import toy_mug
        try:
            SceneRenderer(build_scene([toy_mug()], [np.eye(4)]), (64, 48))
        except OvgraspError as e:
            print("OVGRASP_ERROR", e.message, "|", e.hint)
        else:
            print("RENDERED")
    """)
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MUJOCO_GL"] = "glfw"
    env["PYTHONPATH"] = os.path.dirname(__file__)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60).stdout
    if "RENDERED" in out:
        pytest.skip("GLFW found a display here")
    assert "OVGRASP_ERROR could not create an OpenGL context" in out, out
    assert "apt-get install libegl1" in out and "MUJOCO_GL=osmesa" in out
    assert "set MUJOCO_GL=egl" in out     # glfw was chosen: say how to pick EGL instead


def test_egl_is_the_default_when_mujoco_is_imported_after_perception():
    code = ("import os, ovgrasp_studio.perception, mujoco; "
            "from ovgrasp_studio.perception.gl import active_backend; print(os.environ['MUJOCO_GL'], active_backend())")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["egl", "egl"], out.stderr


@pytest.mark.skipif(importlib.util.find_spec("ovgrasp_studio.objects.library") is None,
                    reason="object library not built yet")
@pytest.mark.parametrize("name", ["mug/000", "hammer/000", "bottle/000"])
def test_library_objects_give_full_clouds_on_their_surface(name):
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.perception.observe import observe

    obj = load_object(name)
    obs = observe(obj, np.eye(4), seed=0, shadows=False)   # 640x480, 4096 points
    assert len(obs.cloud) == 4096
    dist, face = surface_distance_and_face(obj, np.eye(4), obs.cloud.points)
    assert np.median(dist) < 1e-3 and np.percentile(dist, 99) < 2e-3
    assert np.mean(obj.face_part[face] == obs.cloud.part_id) > 0.98
    assert len(np.unique(obs.cloud.part_id)) >= 2   # the view shows more than one part
