"""Relax a few crowded triangles with the rest of the sphere held still: before the global
solve, and after each global step that they cut short.

A Tutte start of a shape with long extremities leaves a few hundred crowded triangles with
nearly all of the distortion energy (horse: 100 of 97k triangles hold 90 % of it). Global
Newton steps are then cut short at those triangles' flips, so every vertex pays for them for
dozens of iterations. Minimizing the energy over a neighbourhood of those triangles first, with
the rest of the sphere held still, costs a fraction of a global iteration per step. The
global steps that follow are still cut, each by the handful of triangles it squeezes most;
:class:`SqueezeRelief` relaxes those after the step, so the next one can go further.
"""

import time
from dataclasses import dataclass

import numpy as np

from .trust_region import minimize_on_spheres

SHARE = 0.99  # the hot triangles: the fewest that hold this share of the energy
RINGS = 2  # edge rings around them that move too
MAX_REGION = 0.25  # skip when the region would cover more than this fraction of the triangles
TOLERANCE = 1e-2  # stop after two accepted steps that each gain less than 1 %
RELIEF_ITERATIONS = 5  # trust-region steps over the squeezed triangles after a cut global step
RELIEF_TOLERANCE = 1e-3


@dataclass
class HotSpotReport:
    hot_triangles: int = 0  # 0 when skipped
    region_triangles: int = 0
    iterations: int = 0
    region_energy_before: float = 0.0  # of the region's triangles; the others' do not change
    region_energy_after: float = 0.0
    seconds: float = 0.0


def hot_region(energy, S, adjacency, rings=RINGS, share=SHARE, max_region=MAX_REGION):
    """Movable vertices (n,) bool and the triangles touching them (k,), around the fewest
    triangles that hold ``share`` of the energy at ``S`` (n, 3), and their count; None when even
    those triangles are more than ``max_region`` of the mesh (the energy is spread out).
    ``adjacency``: the mesh's (n, n) vertex adjacency (:func:`topology.vertex_adjacency`)."""
    F = energy.F
    values = energy.triangle_values(S)
    most = max(int(max_region * len(F)), 1)
    top = np.argpartition(values, len(F) - most)[len(F) - most:]  # O(m), unlike a full sort
    if values[top].sum() < share * values.sum():
        return None
    order = top[np.argsort(values[top])[::-1]]
    hot_count = int(np.searchsorted(np.cumsum(values[order]), share * values.sum())) + 1
    return (*_with_rings(adjacency, F, order[:hot_count], rings), hot_count)


def _with_rings(adjacency, F, triangles, rings):
    """The corners of ``triangles`` (k,) and ``rings`` edge rings around them, as (n,) bool, and
    the triangles touching those vertices (j,)."""
    movable = np.zeros(adjacency.shape[0], dtype=bool)
    movable[F[triangles].ravel()] = True
    for _ in range(rings):
        movable |= adjacency @ movable.astype(np.float64) > 0
    return movable, np.flatnonzero(movable[F].any(axis=1))


def _relax_region(energy, S, movable, faces, **options):
    """``S`` with the vertices ``movable`` (n,) bool moved to lower the energy of the triangles
    ``faces`` (k,), which must hold every triangle touching them; and the TrustRegionReport."""
    vertices = np.unique(energy.F[faces])
    local, report = minimize_on_spheres(energy.restricted(faces, vertices), S[vertices],
                                        movable=movable[vertices], **options)
    S = S.copy()
    S[vertices] = local
    return S, report


def relax_hot_spots(energy, S, adjacency, max_iterations=100, time_limit=None, progress=None):
    """``S`` (n, 3) with its hot region relaxed (other vertices unchanged), and a HotSpotReport.
    ``adjacency``: the mesh's (n, n) vertex adjacency.

    ``progress(iteration, region energy)`` is called after each accepted step, as by
    :func:`trust_region.minimize_on_spheres`.
    """
    started = time.perf_counter()
    region = hot_region(energy, S, adjacency)
    report = HotSpotReport()
    if region is not None and len(region[1]) <= MAX_REGION * len(energy.F):
        movable, faces, report.hot_triangles = region
        S, tr = _relax_region(energy, S, movable, faces, max_iterations=max_iterations, time_limit=time_limit,
                              relative_tolerance=TOLERANCE, progress=progress)
        report.region_triangles, report.iterations = len(faces), tr.iterations
        report.region_energy_before, report.region_energy_after = tr.energy_start, tr.energy
    report.seconds = time.perf_counter() - started
    return S, report


class SqueezeRelief:
    """The ``after_cut`` of :func:`trust_region.minimize_on_spheres` for the global solve: the
    triangles a cut step squeezed and two edge rings around them get :data:`RELIEF_ITERATIONS`
    trust-region steps with every other vertex held still (none when that region would be over
    :data:`MAX_REGION` of the mesh: a step squeezed that widely is the global solve's to fix).

    Measured on the horse: 47 → 39 global iterations, the global stage 10.5–10.8 s → 9.4–9.7 s
    (34 reliefs of about 600 triangles, 0.73 s of it), the final energy 171 against 168 and
    99.90 % against 99.91 % of the triangles within 4× of their area share. Five steps beat
    three (35 iterations, but a stop at energy 189) and ten (no fewer iterations).
    """

    def __init__(self, energy, adjacency):
        self.energy = energy
        self.adjacency = adjacency  # (n, n), :func:`topology.vertex_adjacency` of energy.F

    def __call__(self, S, triangles):
        """``(S relaxed (n, 3), energy gain, figures)`` for the squeezed ``triangles`` (k,)."""
        started = time.perf_counter()
        movable, faces = _with_rings(self.adjacency, self.energy.F, triangles, RINGS)
        if len(faces) > MAX_REGION * len(self.energy.F):
            return S, 0.0, {"skipped": 1}
        S, report = _relax_region(self.energy, S, movable, faces, max_iterations=RELIEF_ITERATIONS,
                                  relative_tolerance=RELIEF_TOLERANCE)
        figures = {"regions": 1, "triangles": len(faces), "iterations": report.iterations,
                   "seconds": time.perf_counter() - started}
        return S, report.energy_start - report.energy, figures
