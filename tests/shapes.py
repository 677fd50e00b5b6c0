"""Small meshes built in numpy for hand-checkable tests."""

import numpy as np

from headless.bench.shapes import icosahedron, icosphere, split_four  # noqa: F401 (re-exported)


def tetrahedron():
    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    return V, F


def octahedron():
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return V, F


def torus(rings=12, sides=8, R=2.0, r=0.5):
    i, j = np.meshgrid(np.arange(rings), np.arange(sides), indexing="ij")
    u, v = 2 * np.pi * i / rings, 2 * np.pi * j / sides
    V = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], -1).reshape(-1, 3)
    idx = lambda a, b: (a % rings) * sides + (b % sides)  # noqa: E731
    a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F


def remove_faces(V, F, faces):
    keep = np.ones(len(F), dtype=bool)
    keep[faces] = False
    return V, F[keep]


def disjoint_union(*meshes):
    Vs, Fs, offset = [], [], 0
    for V, F in meshes:
        Vs.append(V)
        Fs.append(F + offset)
        offset += len(V)
    return np.vstack(Vs), np.vstack(Fs)


def holed_slab(holes=2):
    """A closed slab of unit cubes with ``holes`` square tunnels through it (genus = holes),
    outward-facing triangles."""
    solid = np.ones((2 * holes + 1, 3), dtype=bool)
    solid[1::2, 1] = False
    index, faces = {}, []

    def quad(*corners):
        a, b, c, d = (index.setdefault(corner, len(index)) for corner in corners)
        faces.extend([(a, b, c), (a, c, d)])

    def is_solid(x, y):
        return 0 <= x < solid.shape[0] and 0 <= y < solid.shape[1] and solid[x, y]

    for x, y in zip(*np.nonzero(solid)):
        x, y = int(x), int(y)
        quad((x, y, 1), (x + 1, y, 1), (x + 1, y + 1, 1), (x, y + 1, 1))
        quad((x, y, 0), (x, y + 1, 0), (x + 1, y + 1, 0), (x + 1, y, 0))
        if not is_solid(x - 1, y):
            quad((x, y, 0), (x, y, 1), (x, y + 1, 1), (x, y + 1, 0))
        if not is_solid(x + 1, y):
            quad((x + 1, y, 0), (x + 1, y + 1, 0), (x + 1, y + 1, 1), (x + 1, y, 1))
        if not is_solid(x, y - 1):
            quad((x, y, 0), (x + 1, y, 0), (x + 1, y, 1), (x, y, 1))
        if not is_solid(x, y + 1):
            quad((x, y + 1, 0), (x, y + 1, 1), (x + 1, y + 1, 1), (x + 1, y + 1, 0))
    V = np.array(sorted(index, key=index.get), dtype=np.float64)
    return V, np.array(faces, dtype=np.int64)
