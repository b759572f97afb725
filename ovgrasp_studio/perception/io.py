"""Point clouds on disk: PLY (ascii, binary little/big endian) and NPZ. Writes are atomic.

The PLY reader takes the vertex element of any PLY (open3d, PCL, MeshLab, CloudCompare
write these): x, y, z; optional nx, ny, nz; optional red, green, blue (uchar, or float
in [0, 1]); optional object_id, part_id (written by this module). Other elements (faces)
and properties are skipped.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

import numpy as np

from ovgrasp_studio.atomic import load_npz, save_npz, write_bytes
from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.perception.cloud import DEFAULT_MIN_POINTS, PointCloud

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
COLOR_NAMES = (("red", "green", "blue"), ("r", "g", "b"), ("diffuse_red", "diffuse_green", "diffuse_blue"))
MAX_HEADER_BYTES = 1 << 16


def _bad(path, what: str) -> InvalidInputError:
    return InvalidInputError(f"{path}: {what}", hint="check that the file is a complete PLY point cloud "
                                                     "(e.g. re-export it with open3d.io.write_point_cloud)")


def _read_bytes(path) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise NotFoundError(f"point cloud file {path} does not exist", hint="check the path") from None
    except IsADirectoryError:
        raise InvalidInputError(f"{path} is a directory, not a point cloud file") from None


def _parse_header(path, data: bytes):
    if not data.startswith(b"ply"):
        raise _bad(path, "not a PLY file (it does not start with 'ply')")
    end = data.find(b"end_header", 0, MAX_HEADER_BYTES)
    if end < 0:
        raise _bad(path, "PLY header has no 'end_header' line")
    body_start = data.index(b"\n", end) + 1 if b"\n" in data[end:end + 64] else len(data)
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    fmt, elements = None, []  # elements: [name, count, [(prop, dtype) | (prop, (count_t, item_t))]]
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) < 2 or words[1] not in FORMATS:
                raise _bad(path, f"unknown PLY format {' '.join(words[1:])!r}")
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise _bad(path, f"malformed element line {line!r}")
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property":
            if not elements:
                raise _bad(path, "property before any element")
            if words[-1] in [name for name, _ in elements[-1][2]]:
                raise _bad(path, f"element {elements[-1][0]!r} declares property {words[-1]!r} twice")
            if len(words) == 5 and words[1] == "list" and words[2] in PLY_TYPES and words[3] in PLY_TYPES:
                elements[-1][2].append((words[4], (PLY_TYPES[words[2]], PLY_TYPES[words[3]])))
            elif len(words) == 3 and words[1] in PLY_TYPES:
                elements[-1][2].append((words[2], PLY_TYPES[words[1]]))
            else:
                raise _bad(path, f"unsupported property line {line!r}")
        else:
            raise _bad(path, f"unexpected header line {line!r}")
    if fmt is None:
        raise _bad(path, "PLY header has no format line")
    return fmt, elements, body_start


def _read_vertex_table(path, data: bytes) -> dict[str, np.ndarray]:
    fmt, elements, offset = _parse_header(path, data)
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise _bad(path, "PLY file has no vertex element")
    if fmt == "ascii":
        lines = data[offset:].decode("ascii", errors="replace").splitlines()
        row = 0
        for name, count, props in elements:
            if name == "vertex":
                if any(isinstance(t, tuple) for _, t in props):
                    raise _bad(path, "list properties on vertices are not supported")
                rows = [ln.split() for ln in lines[row:row + count]]
                if len(rows) < count:
                    raise _bad(path, f"file ends early: {len(rows)} of {count} vertices")
                # row by row: a short row and a long one would otherwise add up to the right
                # total and shift every coordinate in between
                wrong = next((i for i, r in enumerate(rows) if len(r) != len(props)), None)
                if wrong is not None:
                    raise _bad(path, f"vertex row {wrong + 1} holds {len(rows[wrong])} values, the header "
                                     f"declares {len(props)} properties ({' '.join(p for p, _ in props)})")
                try:
                    table = np.array(rows, dtype=np.float64).reshape(count, len(props))
                except ValueError:
                    raise _bad(path, "vertex rows do not hold one number per property") from None
                return {p: table[:, i].astype(t) for i, (p, t) in enumerate(props)}
            row += count
    endian = FORMATS[fmt]
    for name, count, props in elements:
        if any(isinstance(t, tuple) for _, t in props):
            if name == "vertex":
                raise _bad(path, "list properties on vertices are not supported")
            offset = _skip_list_element(path, data, offset, count, props, endian)
            continue
        dtype = np.dtype([(p, endian + t) for p, t in props])
        if name == "vertex":
            if len(data) - offset < dtype.itemsize * count:
                raise _bad(path, f"file ends early: room for {(len(data) - offset) // max(dtype.itemsize, 1)} "
                                 f"of {count} vertices")
            table = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            return {p: table[p].astype(table.dtype[p].newbyteorder("=")) for p in table.dtype.names}
        offset += dtype.itemsize * count
    raise AssertionError("unreachable: vertex element checked above")


def _skip_list_element(path, data: bytes, offset: int, count: int, props, endian: str) -> int:
    """Step over a binary element with list properties (faces stored before vertices)."""
    for _ in range(count):
        for _, t in props:
            if isinstance(t, tuple):
                n_t, item_t = np.dtype(endian + t[0]), np.dtype(endian + t[1])
                if offset + n_t.itemsize > len(data):
                    raise _bad(path, "file ends inside a list element")
                n = int(np.frombuffer(data, n_t, 1, offset)[0])
                offset += n_t.itemsize + n * item_t.itemsize
            else:
                offset += np.dtype(t).itemsize
    return offset


def read_ply(path: str | os.PathLike, *, min_points: int = DEFAULT_MIN_POINTS) -> PointCloud:
    table = _read_vertex_table(path, _read_bytes(path))
    missing = [c for c in "xyz" if c not in table]
    if missing:
        raise _bad(path, f"vertices have no {', '.join(missing)} coordinate (found: {', '.join(table)})")
    points = np.stack([table[c] for c in "xyz"], axis=1).astype(np.float32)
    colors = None
    for names in COLOR_NAMES:
        if all(n in table for n in names):
            c = np.stack([table[n] for n in names], axis=1)
            if np.issubdtype(c.dtype, np.floating):  # some tools write colours as floats in [0, 1]
                c = np.clip(np.round(np.nan_to_num(c) * 255.0), 0, 255)
            colors = np.clip(c, 0, 255).astype(np.uint8)
            break
    normals = np.stack([table[n] for n in ("nx", "ny", "nz")], axis=1).astype(np.float32) \
        if all(n in table for n in ("nx", "ny", "nz")) else None
    ids = {k: table[k].astype(np.int32) for k in ("object_id", "part_id") if k in table}
    try:
        return PointCloud(points=points, colors=colors, normals=normals, min_points=min_points, **ids)
    except InvalidInputError as e:
        raise InvalidInputError(f"{path}: {e.message}", hint=e.hint) from None


def write_ply(path: str | os.PathLike, cloud: PointCloud, *, binary: bool = True) -> None:
    """PLY with x y z (float), nx ny nz (if any), red green blue (uchar), object_id / part_id (int, if any)."""
    columns = [("x", "f4", cloud.points[:, 0]), ("y", "f4", cloud.points[:, 1]), ("z", "f4", cloud.points[:, 2])]
    if cloud.normals is not None:
        columns += [(n, "f4", cloud.normals[:, i]) for i, n in enumerate(("nx", "ny", "nz"))]
    columns += [(n, "u1", cloud.colors[:, i]) for i, n in enumerate(("red", "green", "blue"))]
    for name in ("object_id", "part_id"):
        if getattr(cloud, name) is not None:
            columns.append((name, "i4", getattr(cloud, name)))
    ply_name = {"f4": "float", "u1": "uchar", "i4": "int"}
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0", "comment written by ovgrasp-studio",
              f"element vertex {len(cloud)}"]
    header += [f"property {ply_name[t]} {n}" for n, t, _ in columns]
    header.append("end_header")
    head = ("\n".join(header) + "\n").encode("ascii")
    if binary:
        table = np.empty(len(cloud), dtype=[(n, "<" + t) for n, t, _ in columns])
        for n, _, values in columns:
            table[n] = values
        write_bytes(path, head + table.tobytes())
    else:
        buf = io.BytesIO()
        fmt = ["%.9g" if t == "f4" else "%d" for _, t, _ in columns]
        np.savetxt(buf, np.stack([v.astype(np.float64) for _, _, v in columns], axis=1), fmt=fmt, delimiter=" ")
        write_bytes(path, head + buf.getvalue())


def write_npz(path: str | os.PathLike, cloud: PointCloud) -> None:
    save_npz(path, **cloud.to_arrays())


def read_npz(path: str | os.PathLike, *, min_points: int = DEFAULT_MIN_POINTS) -> PointCloud:
    if not Path(path).exists():
        raise NotFoundError(f"point cloud file {path} does not exist", hint="check the path")
    try:
        arrays = load_npz(path)
    except (zipfile.BadZipFile, OSError, EOFError, KeyError, AttributeError) as e:
        raise InvalidInputError(f"{path}: not a readable .npz file ({e})",
                                hint="write clouds with ovgrasp_studio.perception.io.write_npz") from None
    except ValueError as e:  # e.g. object arrays, which would need unpickling: refused
        raise InvalidInputError(f"{path}: the .npz holds data that cannot be loaded safely ({e})",
                                hint="store plain numeric arrays only; pickled objects are never loaded") from None
    try:
        return PointCloud.from_arrays(arrays, min_points=min_points)
    except InvalidInputError as e:
        raise InvalidInputError(f"{path}: {e.message}", hint=e.hint) from None


def read_cloud(path: str | os.PathLike, *, min_points: int = DEFAULT_MIN_POINTS) -> PointCloud:
    """Read a .ply or .npz point cloud."""
    suffix = Path(path).suffix.lower()
    if suffix == ".ply":
        return read_ply(path, min_points=min_points)
    if suffix == ".npz":
        return read_npz(path, min_points=min_points)
    raise InvalidInputError(f"{path}: unknown point cloud format {suffix or '(no suffix)'!r}",
                            hint="use a .ply or .npz file")


def write_cloud(path: str | os.PathLike, cloud: PointCloud, *, binary: bool = True) -> None:
    suffix = Path(path).suffix.lower()
    if suffix == ".ply":
        write_ply(path, cloud, binary=binary)
    elif suffix == ".npz":
        write_npz(path, cloud)
    else:
        raise InvalidInputError(f"{path}: unknown point cloud format {suffix or '(no suffix)'!r}",
                                hint="use a .ply or .npz file")
