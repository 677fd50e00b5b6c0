"""Spherical geometry images: a surface resampled on the octahedral square (DESIGN §Pipeline 3)."""

import time
from dataclasses import dataclass

import numpy as np

from .bake import bake_matrix, readback_matrix
from .metrics import vertex_errors
from .sphere_quality import map_quality
from .threads import one_blas_thread


class BakeError(ValueError):
    """The sphere map cannot be baked (for instance it has flipped triangles)."""


@dataclass
class GeometryImage:
    """A baked geometry image. ``positions`` is (size², 3), row 0 at ``v = -1`` (bottom)."""

    size: int
    positions: np.ndarray
    bbox_min: np.ndarray
    bbox_max: np.ndarray
    report: dict

    def rgba(self):
        """Raw xyz in RGB, alpha 1: (size², 4) float32."""
        return np.column_stack([self.positions, np.ones(len(self.positions))]).astype(np.float32)

    def remesh(self):
        """The closed mesh the image describes, ``(V, F)`` (see :mod:`remesh`)."""
        from .remesh import remesh

        return remesh(self.positions, self.size)

    def normal_rgba(self):
        """Unit normals of the remeshed surface per pixel, mapped to 0–1 like a normal map."""
        from .normals import vertex_normals
        from .remesh import grid_topology

        pixel_vertex, F = grid_topology(self.size)
        V, _ = self.remesh()
        N = vertex_normals(V, F)[pixel_vertex]
        return np.column_stack([0.5 * N + 0.5, np.ones(len(N))]).astype(np.float32)

    def preview_rgba(self):
        """Positions scaled into 0–1 by the bounding box, for looking at."""
        extent = np.where(self.bbox_max > self.bbox_min, self.bbox_max - self.bbox_min, 1.0)
        return np.column_stack([(self.positions - self.bbox_min) / extent, np.ones(len(self.positions))]).astype(np.float32)


@one_blas_thread
def bake_geometry_image(V, F, S, size, n_original=None):
    """Bake the surface ``V`` (n, 3), ``F`` (m, 3) through its sphere map ``S`` (n, 3).

    Parameters
    ----------
    n_original : int or None
        Vertices that are the user's (the rest are temporary hole-filling ones); the
        round-trip error is measured on them only.

    Returns
    -------
    GeometryImage, with a report of the round trip (``mse``, ``psnr_seed``, ``psnr``) and timings.
    """
    flips = map_quality(V, F, S)["flips"]
    if flips:
        raise BakeError(f"the sphere map has {flips} flipped triangles; run Parameterize again")
    started = time.perf_counter()
    B = bake_matrix(S, F, size)
    R = readback_matrix(S, size)
    matrices = time.perf_counter() - started
    started = time.perf_counter()
    positions = B @ V
    bake = time.perf_counter() - started
    k = len(V) if n_original is None else n_original
    errors = vertex_errors(V[:k], (R @ positions)[:k])
    report = dict(size=size, matrix_seconds=matrices, bake_seconds=bake, **errors)
    return GeometryImage(size, positions, V[:k].min(axis=0), V[:k].max(axis=0), report)
