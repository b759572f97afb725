"""Views splatted from the cloud: index maps agree with projection, the nearest point wins, fast."""

import time

import numpy as np
import pytest
import trimesh

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.views import View, render_views, splat


def _mug_cloud(n=4096, seed=0):
    body = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)
    handle = trimesh.creation.torus(0.03, 0.007)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.05, 0, 0])
    n_body = int(0.75 * n)
    pb, _ = trimesh.sample.sample_surface(body, n_body, seed=seed)
    ph, _ = trimesh.sample.sample_surface(handle, n - n_body, seed=seed + 1)
    colors = np.vstack([np.tile([200, 60, 60], (n_body, 1)), np.tile([60, 60, 200], (n - n_body, 1))]).astype(np.uint8)
    return np.vstack([pb, ph]), colors


@pytest.fixture(scope="module")
def cloud():
    return _mug_cloud()


def test_views_see_the_whole_cloud_without_holes(cloud):
    points, colors = cloud
    views = render_views(points, colors, n_views=6, image_size=128)
    assert len(views) == 6
    for v in views:
        assert v.rgb.shape == (128, 128, 3) and v.rgb.dtype == np.uint8
        assert v.depth.dtype == np.float32 and v.index.dtype == np.int32
        uv, z, in_frame = v.project(points)
        assert in_frame.all()                              # the bounding sphere fits the fov
        hit = v.index >= 0
        assert np.isinf(v.depth[~hit]).all() and np.isfinite(v.depth[hit]).all()
        assert (v.rgb[~hit] == 255).all()                  # white background
        assert _pinholes(hit) < 0.01 * hit.sum()          # splats close the surface
    sparse = render_views(points, colors, n_views=1, image_size=128, radius_scale=0.3)[0]
    assert _pinholes(sparse.index >= 0) > 0.05 * (sparse.index >= 0).sum()    # the check can fail
    # cameras are spread around: their positions differ in azimuth by 60°
    az = [v.azimuth for v in views]
    assert np.allclose(np.diff(az), np.pi / 3)


def _pinholes(hit):
    """Empty pixels with at least 3 of their 4 neighbours drawn."""
    p = np.pad(hit, 1)
    around = p[:-2, 1:-1].astype(int) + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:]
    return int(((~hit) & (around >= 3)).sum())


def test_single_pixel_splats_project_into_their_pixel(cloud):
    points, colors = cloud
    for v in render_views(points, colors, n_views=3, image_size=96, radius_scale=0.0, close_gaps=False):
        rows, cols = np.nonzero(v.index >= 0)
        uv, z, _ = v.project(points[v.index[rows, cols]])
        assert np.array_equal(np.rint(uv[:, 0]), cols) and np.array_equal(np.rint(uv[:, 1]), rows)
        assert np.allclose(v.depth[rows, cols], z, atol=1e-6)


def test_index_map_nearest_point_wins_against_brute_force():
    rng = np.random.default_rng(3)
    n, w, h = 300, 40, 30
    uv = rng.uniform([0, 0], [w - 1, h - 1], size=(n, 2)).astype(np.float32)
    z = rng.uniform(0.5, 2.0, n).astype(np.float32)
    radius = rng.uniform(0.0, 3.0, n)
    ok = rng.random(n) > 0.1
    index, depth = splat(uv, z, ok, radius, w, h)
    px = np.rint(uv)
    for r in range(h):
        for c in range(w):
            d2 = (px[:, 0] - c) ** 2 + (px[:, 1] - r) ** 2
            covers = ok & (d2 <= np.maximum(radius, 0.5) ** 2)
            if not covers.any():
                assert index[r, c] == -1 and np.isinf(depth[r, c])
            else:
                best = np.flatnonzero(covers)[np.argmin(z[covers])]
                assert index[r, c] == best and depth[r, c] == z[best]


def test_splatted_pixels_lie_within_the_disk_of_their_point(cloud):
    points, colors = cloud
    v = render_views(points, colors, n_views=1, image_size=160, max_radius=4, close_gaps=False)[0]
    rows, cols = np.nonzero(v.index >= 0)
    uv, _, _ = v.project(points[v.index[rows, cols]])
    assert np.abs(np.rint(uv) - np.stack([cols, rows], 1)).max() <= 4
    filled = render_views(points, colors, n_views=1, image_size=160, max_radius=4)[0]    # + 2 fill passes
    rows, cols = np.nonzero(filled.index >= 0)
    uv, _, _ = filled.project(points[filled.index[rows, cols]])
    assert np.abs(np.rint(uv) - np.stack([cols, rows], 1)).max() <= 6


def test_visibility_separates_front_and_back(cloud):
    points, colors = cloud
    side = (np.arange(len(points)) < 3072) & (np.abs(points[:, 2]) < 0.045)    # the body's wall
    leaks = []
    for close in (True, False):
        # seen from +y at the height of the centroid, the handle (at +x) hides no part of the body
        v = render_views(points, colors, n_views=1, image_size=128, elevation=0.0, azimuth0=np.pi / 2,
                         close_gaps=close)[0]
        vis = v.visible(points)
        assert vis[side & (points[:, 1] > 0.01)].mean() > 0.9
        assert set(np.unique(v.index[v.index >= 0])) <= set(np.flatnonzero(vis))
        leaks.append(vis[side & (points[:, 1] < -0.03)].mean())      # the far wall, away from the silhouette
    # the far wall shows only through the gaps between disks, which fill_pinholes closes
    assert leaks[0] < 0.04 and leaks[1] > 2 * leaks[0]


def test_deterministic_and_round_trip(cloud):
    points, colors = cloud
    a = render_views(points, colors, n_views=2, image_size=64)
    b = render_views(points, colors, n_views=2, image_size=64)
    assert all(np.array_equal(x.index, y.index) and np.array_equal(x.rgb, y.rgb) for x, y in zip(a, b))
    c = View.from_arrays(a[0].to_arrays())
    assert np.array_equal(c.index, a[0].index) and np.allclose(c.camera.K, a[0].camera.K)
    assert np.allclose(c.project(points)[0], a[0].project(points)[0])


def test_speed_4096_points_6_views_256(cloud):
    points, colors = cloud
    render_views(points, colors)                    # warm up
    best = min(_timed(lambda: render_views(points, colors)) for _ in range(3))
    assert best < 0.6, f"{best * 1e3:.0f} ms"       # ~70 ms on an idle 2-core machine; slack for a shared one


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


@pytest.mark.parametrize("points,colors,msg", [
    (np.zeros((0, 3)), np.zeros((0, 3), np.uint8), "shape"),
    (np.full((5, 3), np.nan), np.zeros((5, 3), np.uint8), "NaN"),
    (np.zeros((5, 2)), np.zeros((5, 3), np.uint8), "shape"),
    (np.random.rand(5, 3), np.zeros((4, 3), np.uint8), "colors"),
    (np.random.rand(5, 3), np.full((5, 3), 300), "uint8"),
])
def test_bad_clouds_raise(points, colors, msg):
    with pytest.raises(InvalidInputError, match=msg):
        render_views(points, colors)


def test_fill_pinholes_closes_gaps_but_keeps_silhouettes_and_openings():
    from ovgrasp_studio.grounding.views import fill_pinholes
    depth = np.full((40, 40), 1.0, np.float32)
    index = np.arange(1600, dtype=np.int32).reshape(40, 40)
    depth[10, 10] = 2.0                       # a pinhole showing a far surface
    depth[20:30, 20] = 2.0                    # a 1-pixel crack
    depth[:, 33:] = 2.0                       # a far surface beside the near one's silhouette
    depth[2:8, 20:30] = np.inf                # an opening wider than 2 x reach
    index[depth == np.inf] = -1
    i2, d2 = fill_pinholes(index, depth, tolerance=0.1, reach=2, crack_reach=2)
    assert d2[10, 10] == 1.0 and i2[10, 10] in index[9:12, 9:12]
    assert (d2[20:30, 20] == 1.0).all()
    assert (d2[:, 33:] == 2.0).all() and (i2[:, 33:] == index[:, 33:]).all()
    assert np.isinf(d2[3:7, 22:28]).all()
