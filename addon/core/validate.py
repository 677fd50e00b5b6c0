"""Decide whether a triangle mesh is a closed, manifold, genus-0 surface (DESIGN §Pipeline 1)."""

from dataclasses import asdict, dataclass

import numpy as np

from . import topology

MIN_VERTICES = 4
ZERO_AREA_RELATIVE = 1e-14  # face area below this times d² counts as zero


@dataclass
class MeshReport:
    """What :func:`validate_mesh` found. ``reason`` is None when the mesh is accepted."""

    vertices: int
    faces: int
    edges: int
    components: int
    boundary_loops: int
    boundary_edges: int
    non_manifold_edges: int
    non_manifold_vertices: int
    unreferenced_vertices: int
    inconsistent_edges: int
    zero_area_faces: int
    duplicate_faces: int
    non_finite_vertices: int
    euler_characteristic: int
    genus: int | None
    accepted: bool
    closable: bool
    reason: str | None

    def to_dict(self):
        return asdict(self)


def _plural(count, word, plural=None):
    return f"{count} {word if count == 1 else (plural or word + 's')}"


def face_areas(V, F):
    """Areas of the triangles. ``V`` (n, 3) float, ``F`` (m, 3) int → (m,) float64."""
    V = np.asarray(V, dtype=np.float64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def validate_mesh(V, F):
    """Check a triangle mesh against the pipeline's input requirements.

    Parameters
    ----------
    V : (n, 3) float
        Vertex positions.
    F : (m, 3) int
        Triangles.

    Returns
    -------
    MeshReport
        Counts of every defect; ``accepted`` with ``reason=None`` for a closed, manifold,
        genus-0 mesh, otherwise a one-line ``reason`` naming each defect and its count.
        ``closable`` is true when the only defect is boundary loops whose closing by a fan
        per loop would give a genus-0 surface.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    n, m = len(V), len(F)
    if m and (F.min() < 0 or F.max() >= n):
        raise ValueError(f"face indices must lie in 0..{n - 1}")

    finite = np.isfinite(V).all(axis=1)
    used = np.zeros(n, dtype=bool)
    used[F.ravel()] = True
    table = topology.edge_table(F) if m else None
    edges = len(table.edges) if m else 0
    boundary_edges = int(np.sum(table.counts == 1)) if m else 0
    non_manifold_edges = int(np.sum(table.counts > 2)) if m else 0
    components = topology.component_labels(n, F)[0] if m else 0
    loops = 0
    if boundary_edges:
        _, loop = topology.boundary_loops(n, F)
        loops = int(loop.max()) + 1 if len(loop) else 0
    fans = topology.vertex_fan_counts(n, F, table) if m else np.zeros(n, dtype=np.int64)
    non_manifold_vertices = int(np.sum(fans > 1))
    repeated_index = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    if m and finite.all():
        d = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
        zero_area = repeated_index | (face_areas(V, F) <= ZERO_AREA_RELATIVE * d * d)
    else:
        zero_area = repeated_index
    sorted_faces = np.sort(F, axis=1)
    if n < 2 ** 20:  # n³ fits in int64: 1-D keys are much faster than unique rows
        distinct = len(np.unique((sorted_faces[:, 0] * n + sorted_faces[:, 1]) * n + sorted_faces[:, 2]))
    else:
        distinct = len(np.unique(sorted_faces, axis=0))
    duplicate_faces = m - distinct
    chi = int(used.sum()) - edges + m
    manifold = non_manifold_edges == 0 and non_manifold_vertices == 0
    genus = None
    if manifold and components == 1 and (2 - chi - loops) % 2 == 0:
        genus = (2 - chi - loops) // 2

    defects = []
    if n < MIN_VERTICES:
        defects.append(f"only {_plural(n, 'vertex', 'vertices')} (at least {MIN_VERTICES} needed)")
    if (~finite).sum():
        defects.append(f"{_plural(int((~finite).sum()), 'vertex', 'vertices')} with NaN or infinite coordinates")
    if m == 0:
        defects.append("no faces")
    if components > 1:
        defects.append(f"{components} separate components")
    if non_manifold_edges:
        defects.append(f"{_plural(non_manifold_edges, 'non-manifold edge')} (more than two faces)")
    if non_manifold_vertices:
        defects.append(f"{_plural(non_manifold_vertices, 'non-manifold vertex', 'non-manifold vertices')} (pinched face fans)")
    if duplicate_faces:
        defects.append(f"{_plural(duplicate_faces, 'duplicate face')}")
    if zero_area.sum():
        defects.append(f"{_plural(int(zero_area.sum()), 'zero-area face')}")
    if (~used).sum():
        defects.append(f"{_plural(int((~used).sum()), 'loose vertex', 'loose vertices')} (in no face)")
    if table is not None and table.directed_dupes and manifold:
        defects.append(f"{_plural(table.directed_dupes, 'edge')} where neighbouring faces disagree in orientation")
    if genus is not None and genus > 0:
        defects.append(f"genus {genus} (Euler characteristic {chi}{', after closing holes' if loops else ''})")
    closable = bool(loops) and not defects and genus == 0
    if loops:
        hint = "; enable Close Holes to fill them" if closable else ""
        defects.append(f"open: {_plural(loops, 'boundary loop')} ({_plural(boundary_edges, 'boundary edge')}){hint}")
    reason = None
    if defects:
        reason = "; ".join(defects) + ". OctaWave needs one closed, manifold, genus-0 surface"
    return MeshReport(
        vertices=n, faces=m, edges=edges, components=components, boundary_loops=loops,
        boundary_edges=boundary_edges, non_manifold_edges=non_manifold_edges,
        non_manifold_vertices=non_manifold_vertices, unreferenced_vertices=int((~used).sum()),
        inconsistent_edges=int(table.directed_dupes) if table is not None else 0,
        zero_area_faces=int(zero_area.sum()), duplicate_faces=int(duplicate_faces),
        non_finite_vertices=int((~finite).sum()), euler_characteristic=chi, genus=genus,
        accepted=not defects, closable=closable, reason=reason,
    )


class MeshRefused(ValueError):
    """Raised by :func:`require_surface`; ``str()`` is the one-line reason, ``report`` the counts."""

    def __init__(self, reason, report):
        super().__init__(reason)
        self.report = report


def require_surface(V, F, close_holes=False):
    """Return a closed genus-0 triangle mesh to work on, or raise :class:`MeshRefused`.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    close_holes : bool
        Allow closing boundary loops by temporary fans (:func:`close_holes.close_holes`).

    Returns
    -------
    V_work : (n + k, 3) float64
        ``V`` followed by ``k`` temporary fan centres (``k = 0`` for a closed mesh).
    F_work : (m', 3) int64
    report : MeshReport
        The report of the mesh as given (before closing).
    """
    from .close_holes import close_holes as close

    report = validate_mesh(V, F)
    if report.accepted:
        return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64), report
    if not (close_holes and report.closable):
        raise MeshRefused(report.reason, report)
    V_work, F_work = close(V, F)
    closed = validate_mesh(V_work, F_work)
    if not closed.accepted:
        raise MeshRefused(f"closing {report.boundary_loops} holes did not give a valid surface: {closed.reason}", report)
    return V_work, F_work, report
