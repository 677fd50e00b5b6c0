"""Shared meshes as numpy arrays without Blender (for core tests and benchmarks)."""

import numpy as np

from addon.core.mesh_files import read_off


def read_obj_arrays(path):
    """Positions and triangles of an OBJ file (position indices only)."""
    V, F = [], []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if line.startswith("v "):
                V.append(line.split()[1:4])
            elif line.startswith("f "):
                c = [int(t.split("/")[0]) - 1 for t in line.split()[1:]]
                F.extend([c[0], c[i], c[i + 1]] for i in range(1, len(c) - 1))
    return np.array(V, dtype=np.float64), np.array(F, dtype=np.int64)


def read_binary_ply_arrays(path):
    """Positions and triangles of a binary little-endian PLY with float xyz (+ more floats)."""
    with open(path, "rb") as handle:
        header = []
        while not header or header[-1] != "end_header":
            header.append(handle.readline().decode("ascii").strip())
        body = handle.read()
    n = next(int(l.split()[2]) for l in header if l.startswith("element vertex"))
    m = next(int(l.split()[2]) for l in header if l.startswith("element face"))
    start = header.index(next(l for l in header if l.startswith("element vertex")))
    width = 0
    for line in header[start + 1:]:
        if not line.startswith("property") or line.startswith("property list"):
            break
        width += 1
    V = np.frombuffer(body[:n * 4 * width], dtype="<f4").reshape(n, width)[:, :3].astype(np.float64)
    faces = np.frombuffer(body[n * 4 * width:], dtype=np.dtype([("k", "u1"), ("i", "<i4", 3)]), count=m)
    return V, faces["i"].astype(np.int64)


def load(path):
    if path.endswith(".off"):
        return read_off(path)
    if path.endswith(".ply"):
        return read_binary_ply_arrays(path)
    return read_obj_arrays(path)
