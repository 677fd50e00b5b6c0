"""Relax the few triangles that hold most of a starting map's energy, before the global solve.

A Tutte start of a shape with long extremities leaves a few hundred crowded triangles with
nearly all of the distortion energy (horse: 100 of 97k triangles hold 90 % of it). Global
Newton steps are then cut short at those triangles' flips, so every vertex pays for them for
dozens of iterations. Minimizing the energy over a neighbourhood of those triangles first, with
the rest of the sphere held still, costs a fraction of a global iteration per step.
"""

import time
from dataclasses import dataclass

import numpy as np

from .topology import vertex_adjacency
from .trust_region import minimize_on_spheres

SHARE = 0.99  # the hot triangles: the fewest that hold this share of the energy
RINGS = 2  # edge rings around them that move too
MAX_REGION = 0.25  # skip when the region would cover more than this fraction of the triangles
TOLERANCE = 1e-2  # stop after two accepted steps that each gain less than 1 %


@dataclass
class HotSpotReport:
    hot_triangles: int = 0  # 0 when skipped
    region_triangles: int = 0
    iterations: int = 0
    region_energy_before: float = 0.0  # of the region's triangles; the others' do not change
    region_energy_after: float = 0.0
    seconds: float = 0.0


def hot_region(energy, S, rings=RINGS, share=SHARE, max_region=MAX_REGION):
    """Movable vertices (n,) bool and the triangles touching them (k,), around the fewest
    triangles that hold ``share`` of the energy at ``S`` (n, 3); None when even those
    triangles are more than ``max_region`` of the mesh (the energy is spread out)."""
    F, n = energy.F, energy.n
    values = energy.triangle_values(S)
    most = max(int(max_region * len(F)), 1)
    top = np.argpartition(values, len(F) - most)[len(F) - most:]  # O(m), unlike a full sort
    if values[top].sum() < share * values.sum():
        return None
    order = top[np.argsort(values[top])[::-1]]
    hot_count = int(np.searchsorted(np.cumsum(values[order]), share * values.sum())) + 1
    movable = np.zeros(n, dtype=bool)
    movable[F[order[:hot_count]].ravel()] = True
    adjacency = vertex_adjacency(n, F)
    for _ in range(rings):
        movable |= adjacency @ movable.astype(np.float64) > 0
    return movable, np.flatnonzero(movable[F].any(axis=1)), hot_count


def relax_hot_spots(energy, S, max_iterations=100, time_limit=None, progress=None):
    """``S`` (n, 3) with its hot region relaxed (other vertices unchanged), and a HotSpotReport.

    ``progress(iteration, region energy)`` is called after each accepted step, as by
    :func:`trust_region.minimize_on_spheres`.
    """
    started = time.perf_counter()
    region = hot_region(energy, S)
    report = HotSpotReport()
    if region is not None and len(region[1]) <= MAX_REGION * len(energy.F):
        movable, faces, report.hot_triangles = region
        vertices = np.unique(energy.F[faces])
        local, tr = minimize_on_spheres(energy.restricted(faces, vertices), S[vertices], max_iterations=max_iterations,
                                        time_limit=time_limit, relative_tolerance=TOLERANCE, progress=progress,
                                        movable=movable[vertices])
        S = S.copy()
        S[vertices] = local
        report.region_triangles, report.iterations = len(faces), tr.iterations
        report.region_energy_before, report.region_energy_after = tr.energy_start, tr.energy
    report.seconds = time.perf_counter() - started
    return S, report
