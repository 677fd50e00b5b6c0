"""Surface normals of triangle meshes."""

import numpy as np

from .vector import cross


def vertex_normals(V, F):
    """Area-weighted unit vertex normals, (n, 3); zero for vertices in no face."""
    V = np.asarray(V, dtype=np.float64)
    face = cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # length = 2·area
    N = np.stack([np.bincount(F.ravel(), weights=np.repeat(face[:, d], 3), minlength=len(V)) for d in range(3)], 1)
    length = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, length, out=np.zeros_like(N), where=length > 0)
