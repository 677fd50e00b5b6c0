"""Spherical parameterization of a closed genus-0 mesh (DESIGN §Pipeline 2).

``method="trsp"``: a bijective Tutte/stereographic start with a few area-equalizing re-solves,
then trust-region minimization of a distortion energy that balances angle and area on the
product of spheres (first over the neighbourhood of the few triangles that hold most of the
start's energy, when there are such, then over every vertex, relaxing after each step the
triangles its flip limit squeezed). ``method="conformal"``: the
plain Tutte + stereographic map, kept as the baseline the benchmark compares against.
"""

import time

import numpy as np

from .distortion_energy import SymmetricDirichlet
from .hot_spots import SqueezeRelief, relax_hot_spots
from .sphere_quality import map_quality
from .spherical_init import initial_embedding
from .threads import one_blas_thread
from .topology import vertex_adjacency
from .trust_region import minimize_on_spheres
from .validate import MeshRefused, validate_mesh

METHODS = ("trsp", "conformal")
AREA_WEIGHT = 8.0  # β of the area term: what the geometry image's uniform sampling needs
REWEIGHTINGS = 5
RELATIVE_TOLERANCE = 1e-2  # stop after two accepted steps that each gain less than 1 %


class ParameterizationError(RuntimeError):
    """The optimizer could not produce a bijective map; the message says why."""


def signed_volume(V, F):
    """Enclosed signed volume; negative when the faces point inward."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@one_blas_thread
def parameterize(V, F, method="trsp", max_iterations=100, time_limit=None, progress=None, validated=False):
    """Map a closed genus-0 triangle mesh bijectively onto the unit sphere.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
        A closed genus-0 surface; any other mesh raises :class:`validate.MeshRefused` with the
        validation's one-line reason (the check is a few percent of the time).
    method : {"trsp", "conformal"}
    max_iterations : int
        Trust-region iterations at most.
    time_limit : float or None
        Seconds the trust-region stages may take together; the best map so far is kept.
    progress : callable(fraction, message) or None
    validated : bool
        The caller has already checked these very arrays (:func:`validate.require_surface`),
        so the validation is not run again (at 500k faces it takes about 0.7 s).

    Returns
    -------
    S : (n, 3) float64
        Unit sphere positions, one per vertex, in the input order.
    report : dict
        ``method``, ``seconds``, ``init_seconds``, ``hot_spot_seconds`` (with the triangles and
        iterations of that stage), the quality figures of :func:`sphere_quality.map_quality`,
        the trust-region convergence history, and ``relief``: the squeezed-triangle relaxations
        after cut steps (regions, triangles, iterations and seconds, summed, and ``skipped``:
        regions too large to relax locally).
    """
    if method not in METHODS:
        raise ValueError(f"unknown parameterization method '{method}' (choose from {', '.join(METHODS)})")
    started = time.perf_counter()
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if not validated:
        checked = validate_mesh(V, F)
        if not checked.accepted:
            raise MeshRefused(checked.reason, checked)
    inward = signed_volume(V, F) < 0
    work_F = F[:, ::-1] if inward else F  # optimize an outward copy, mirror back at the end
    notify = progress or (lambda fraction, message: None)

    notify(0.0, "initial embedding")
    S, init = initial_embedding(V, work_F, reweightings=REWEIGHTINGS if method == "trsp" else 0)
    init_seconds = time.perf_counter() - started
    report = {"method": method, "init_seconds": init_seconds, "init_pin": init.pin,
              "reweightings": init.reweightings, "inward_faces": inward}
    if init.flips:
        raise ParameterizationError(
            f"the initial embedding has {init.flips} flipped triangles (floating-point crowding on "
            "a very elongated shape); no bijective start for the optimizer")
    if method == "trsp":
        energy = SymmetricDirichlet(V, work_F, area_weight=AREA_WEIGHT)
        adjacency = vertex_adjacency(len(V), work_F)
        notify(0.03, "relaxing crowded spots")
        S, hot = relax_hot_spots(energy, S, adjacency, time_limit=time_limit, progress=lambda i, e: notify(
            0.04, f"relaxing crowded spots {i + 1}: energy of the region {e:.4g}"))
        report.update(hot_spot_triangles=hot.region_triangles, hot_spot_iterations=hot.iterations,
                      hot_spot_seconds=hot.seconds)
        remaining = None if time_limit is None else max(time_limit - hot.seconds, 0.0)
        S, tr = minimize_on_spheres(
            energy, S, max_iterations=max_iterations, time_limit=remaining, relative_tolerance=RELATIVE_TOLERANCE,
            after_cut=SqueezeRelief(energy, adjacency),
            progress=lambda i, e: notify(min(0.05 + 0.95 * (i + 1) / max_iterations, 1.0),
                                         f"trust region {i + 1}: energy {e:.4g}"))
        report.update(iterations=tr.iterations, optimize_seconds=tr.seconds, rejected_steps=tr.rejected_steps,
                      cg_iterations=tr.cg_iterations, energy_start=tr.energy_start, energy=tr.energy,
                      stop_reason=tr.stop_reason, energy_history=tr.energy_history, relief=tr.relief,
                      radius_history=tr.radius_history)
    if inward:
        S = S * np.array([1.0, 1.0, -1.0])
    report["seconds"] = time.perf_counter() - started
    report.update(map_quality(V, F, S))
    notify(1.0, "done")
    return S, report
