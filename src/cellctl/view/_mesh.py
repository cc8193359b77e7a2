"""Triangle meshes read from the files a robot file names: STL (binary or ASCII) and OBJ.

Pure numpy, no viser. A mesh comes back as vertices (V, 3) in the file's own units and faces
(F, 3) of vertex indices; STL's unshared corners are merged, so a mesh is sent to the page with
each vertex once. A file that cannot be read as a mesh raises a ConfigError naming it and why.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cellctl.errors import ConfigError

Mesh = tuple[NDArray[np.float32], NDArray[np.uint32]]  # vertices (V, 3), faces (F, 3)

_STL_HEADER = 80  # bytes, then a uint32 triangle count
_STL_TRIANGLE = 50  # bytes: normal, three corners (12 float32), a uint16 attribute
_STL_VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")


def read_mesh(path: Path) -> Mesh:
    """The triangles of an .stl or .obj file."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read mesh: {exc.strerror}") from exc
    suffix = path.suffix.lower()
    if suffix == ".stl":
        vertices, inverse = np.unique(_stl_corners(data, path), axis=0, return_inverse=True)
        mesh = vertices.astype(np.float32), inverse.reshape(-1, 3).astype(np.uint32)
    elif suffix == ".obj":
        mesh = _obj(data, path)
    else:
        raise ConfigError(f"{path}: not a mesh format read here (.stl, .obj)")
    if not np.all(np.isfinite(mesh[0])):
        raise ConfigError(f"{path}: a vertex is not finite")
    return mesh


def _stl_corners(data: bytes, path: Path) -> NDArray[np.float64]:
    """(3F, 3): every triangle's three corners, in order."""
    text = data.lstrip().startswith(b"solid")
    if len(data) >= _STL_HEADER + 4:
        (count,) = struct.unpack_from("<I", data, _STL_HEADER)
        size = _STL_HEADER + 4 + count * _STL_TRIANGLE
        # Binary: its size is the count's. Some writers pad the end; some begin the header
        # with "solid" as ASCII files do, so only an exact size says binary for those.
        if count == 0 and len(data) == size:
            raise ConfigError(f"{path}: a binary STL of no triangles")
        if count > 0 and (len(data) == size or (len(data) > size and not text)):
            records = np.frombuffer(
                data,
                dtype=np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")]),
                count=count,
                offset=_STL_HEADER + 4,
            )
            return records["corners"].reshape(-1, 3).astype(np.float64)
    if not text:
        raise ConfigError(
            f"{path}: not an STL mesh: {len(data)} bytes are neither a binary STL "
            "(80-byte header, a triangle count, 50 bytes a triangle) nor ASCII ('solid …')"
        )
    try:
        corners = np.array([[float(c) for c in m] for m in _STL_VERTEX.findall(data)])
    except ValueError as exc:
        raise ConfigError(f"{path}: ASCII STL: a vertex is not three numbers ({exc})") from None
    if len(corners) == 0 or len(corners) % 3:
        raise ConfigError(
            f"{path}: ASCII STL: {len(corners)} vertices, not a positive multiple of three"
        )
    return corners


def _obj(data: bytes, path: Path) -> Mesh:
    """Its `v` and `f` lines; polygons fanned into triangles; other lines ignored."""
    vertices: list[list[float]] = []
    faces: list[tuple[int, int, int]] = []
    for number, raw in enumerate(data.decode("utf-8", "replace").splitlines(), start=1):
        words = raw.split()
        if not words or words[0] not in ("v", "f"):
            continue
        try:
            if words[0] == "v":
                vertices.append([float(w) for w in words[1:4]])
                if len(vertices[-1]) != 3:
                    raise ValueError("a vertex needs x, y and z")
                continue
            corners = [_obj_index(w.split("/")[0], len(vertices)) for w in words[1:]]
        except ValueError as exc:
            raise ConfigError(f"{path}: line {number}: {exc}: {raw.strip()!r}") from None
        if len(corners) < 3:
            raise ConfigError(f"{path}: line {number}: a face needs three corners")
        faces += [(corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1)]
    if not faces:
        raise ConfigError(f"{path}: OBJ: no faces")
    return np.array(vertices, dtype=np.float32), np.array(faces, dtype=np.uint32)


def _obj_index(word: str, known: int) -> int:
    """An OBJ vertex reference (1-based, or negative from the end) as a 0-based index."""
    index = int(word)
    index = index - 1 if index > 0 else known + index
    if not 0 <= index < known:
        raise ValueError(f"vertex {word} is not among the {known} defined before it")
    return index
