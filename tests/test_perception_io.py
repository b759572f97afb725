import numpy as np
import open3d as o3d
import pytest
import trimesh

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.perception.cloud import PointCloud
from ovgrasp_studio.perception.io import read_cloud, read_npz, read_ply, write_cloud, write_npz, write_ply


def sample(n=500, normals=True):
    rng = np.random.default_rng(0)
    nrm = rng.normal(size=(n, 3))
    return PointCloud(points=rng.normal(size=(n, 3)) * 0.1, colors=rng.integers(0, 256, (n, 3), dtype=np.uint8),
                      object_id=rng.integers(-2, 3, n).astype(np.int32), part_id=rng.integers(-1, 4, n).astype(np.int32),
                      normals=nrm / np.linalg.norm(nrm, axis=1, keepdims=True) if normals else None)


def assert_same(a, b, fields=("points", "colors", "object_id", "part_id", "normals")):
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip_is_exact(tmp_path, binary):
    pc = sample()
    path = tmp_path / "c.ply"
    write_ply(path, pc, binary=binary)
    assert_same(read_ply(path), pc)
    assert [p.name for p in tmp_path.iterdir()] == ["c.ply"]   # atomic write left no temp file


@pytest.mark.parametrize("ascii_", [True, False])
def test_reads_what_open3d_writes_and_open3d_reads_ours(tmp_path, ascii_):
    pc = sample()
    o = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pc.points.astype(np.float64)))
    o.colors = o3d.utility.Vector3dVector(pc.colors / 255.0)
    o.normals = o3d.utility.Vector3dVector(pc.normals.astype(np.float64))
    path = tmp_path / "o3d.ply"
    assert o3d.io.write_point_cloud(str(path), o, write_ascii=ascii_)
    back = read_ply(path)
    np.testing.assert_allclose(back.points, pc.points, atol=1e-6)
    np.testing.assert_array_equal(back.colors, pc.colors)
    np.testing.assert_allclose(back.normals, pc.normals, atol=1e-6)
    assert back.object_id is None
    ours = tmp_path / "ours.ply"
    write_ply(ours, pc, binary=not ascii_)
    theirs = o3d.io.read_point_cloud(str(ours))
    np.testing.assert_allclose(np.asarray(theirs.points), pc.points, atol=1e-6)
    np.testing.assert_allclose(np.asarray(theirs.colors), pc.colors / 255.0, atol=1e-6)


def test_reads_mesh_plys_big_endian_and_float_colours(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / "mesh.ply"
    mesh.export(path)   # binary, faces after the vertices
    np.testing.assert_allclose(read_ply(path).points, mesh.vertices, atol=1e-6)
    # faces before vertices, big endian, float colours in [0, 1]
    pts = np.random.default_rng(1).normal(size=(70, 3)).astype(">f4")
    col = np.linspace(0, 1, 70 * 3).reshape(70, 3).astype(">f4")
    header = ("ply\nformat binary_big_endian 1.0\nelement face 2\nproperty list uchar int vertex_indices\n"
              "element vertex 70\nproperty float x\nproperty float y\nproperty float z\n"
              "property float red\nproperty float green\nproperty float blue\nend_header\n").encode()
    faces = b"".join(np.uint8(3).tobytes() + np.array([0, 1, 2], ">i4").tobytes() for _ in range(2))
    table = np.empty(70, dtype=[("p", ">f4", 3), ("c", ">f4", 3)])
    table["p"], table["c"] = pts, col
    (tmp_path / "be.ply").write_bytes(header + faces + table.tobytes())
    back = read_ply(tmp_path / "be.ply")
    np.testing.assert_allclose(back.points, pts.astype(np.float32))
    np.testing.assert_array_equal(back.colors, np.round(col * 255).astype(np.uint8))


def test_corrupt_and_wrong_files_give_clear_errors(tmp_path):
    pc = sample(200)
    good = tmp_path / "good.ply"
    write_ply(good, pc)
    data = good.read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[: len(data) - 100])
    with pytest.raises(InvalidInputError, match="ends early") as e:
        read_ply(tmp_path / "cut.ply")
    assert e.value.hint
    (tmp_path / "text.ply").write_text("hello")
    with pytest.raises(InvalidInputError, match="not a PLY file"):
        read_ply(tmp_path / "text.ply")
    (tmp_path / "nohdr.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\n")
    with pytest.raises(InvalidInputError, match="end_header"):
        read_ply(tmp_path / "nohdr.ply")
    (tmp_path / "noxyz.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n")
    with pytest.raises(InvalidInputError, match="no x, y, z"):
        read_ply(tmp_path / "noxyz.ply")
    rows = "\n".join(["0 0 0"] * 99 + ["nan 0 0"])
    (tmp_path / "nan.ply").write_text("ply\nformat ascii 1.0\nelement vertex 100\nproperty float x\n"
                                      "property float y\nproperty float z\nend_header\n" + rows + "\n")
    with pytest.raises(InvalidInputError, match="nan.ply: .*NaN"):
        read_ply(tmp_path / "nan.ply")
    with pytest.raises(NotFoundError):
        read_ply(tmp_path / "missing.ply")
    with pytest.raises(InvalidInputError, match="unknown point cloud format"):
        read_cloud(tmp_path / "c.xyz")


def test_npz_round_trip_and_refusals(tmp_path):
    pc = sample(300, normals=False)
    write_cloud(tmp_path / "c.npz", pc)
    assert_same(read_cloud(tmp_path / "c.npz"), pc)
    np.savez(tmp_path / "pickled.npz", points=np.array([object()] * 3, dtype=object))
    with pytest.raises(InvalidInputError, match="cannot be loaded safely"):
        read_npz(tmp_path / "pickled.npz")
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(InvalidInputError, match="not a readable .npz"):
        read_npz(tmp_path / "junk.npz")
    np.savez(tmp_path / "nopoints.npz", colors=np.zeros((3, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="no 'points'"):
        read_npz(tmp_path / "nopoints.npz")
    with pytest.raises(NotFoundError):
        read_npz(tmp_path / "missing.npz")
    write_npz(tmp_path / "again.npz", pc)
    assert_same(read_npz(tmp_path / "again.npz"), pc)


def test_ascii_rows_with_the_wrong_number_of_values_are_refused(tmp_path):
    """A short row and a long one add up to the right total: every coordinate between them would
    shift silently (issue #19)."""
    rows = ["0 0 0"] * 200
    rows[10], rows[20] = "1 2", "3 4 5 6"
    path = tmp_path / "shifted.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 200\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n" + "\n".join(rows) + "\n")
    with pytest.raises(InvalidInputError, match="vertex row 11 holds 2 values, the header declares 3") as e:
        read_ply(path)
    assert e.value.hint
