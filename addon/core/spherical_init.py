"""Bijective initial spherical embeddings: Tutte in the plane, then inverse stereographic.

One face is removed and pinned to a triangle; the rest is solved as a Tutte embedding with
positive, row-normalized edge weights (convex combination maps are bijective), then lifted
to the sphere (the few long thin triangles whose chords that lift turns over get new heights
for their corners: :func:`relift_flips`). Optionally the edge weights are re-solved a few
times, each multiplied by a power of the local area ratio, so that regions the map crowds
expand (area equalization).
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize_scalar
from scipy.sparse.csgraph import dijkstra

from .multigrid import one_solve
from .sphere_quality import spherical_triangle_areas
from .topology import boundary_loops, edge_table, vertex_adjacency
from .vector import cross


@dataclass
class InitReport:
    pin: str  # "face" or "extremity loop"
    reweightings: int
    log_area_spread: float  # Σ share_t · (log area ratio_t)², 0 for an area-preserving map
    flips: int


def inverse_stereographic(X, scale):
    """Plane points ``X`` (n, 2) scaled by ``scale`` → unit sphere (n, 3); infinity is +z."""
    X = np.asarray(X) * scale
    r2 = np.sum(X * X, axis=1)
    return np.column_stack([2 * X[:, 0], 2 * X[:, 1], r2 - 1]) / (r2 + 1)[:, None]


def _log_area_spread(S, F, share):
    """``(Σ share·log²(ratio), log ratio per face)`` with ratio = spherical / mesh area share."""
    areas = spherical_triangle_areas(S, F) / (4 * np.pi)
    log_ratio = np.log(np.clip(areas, 1e-300, None) / share)
    return float(np.sum(share * log_ratio * log_ratio)), log_ratio


class TutteSolver:
    """Tutte embedding with pinned vertices, for any positive edge weights.

    ``pinned`` vertices sit at ``pinned_xy`` (on the unit circle); every other vertex is the
    weighted average of its neighbours: a symmetric positive definite system on the free
    vertices, factorized in SuperLU's symmetric mode (2–3× faster than its default column
    ordering: 5k / 50k free vertices 0.08 / 1.7 s → 0.04 / 0.7 s) or, above 60k, solved by
    multigrid-preconditioned CG (250k: 3.0 → 1.8 s). ``cap`` lists the vertices of the second disk, lifted
    by :func:`lift_to_sphere` into the cap the pinned loop bounds.
    """

    def __init__(self, F, n, pinned, pinned_xy, cap=()):
        self.n = n
        self.pinned = np.asarray(pinned, dtype=np.int64)
        self.pinned_xy = np.asarray(pinned_xy, dtype=np.float64)
        self.free = np.setdiff1d(np.arange(n), self.pinned)
        self.cap = np.asarray(cap, dtype=np.int64)
        self.table = edge_table(F)

    def system(self, weights):
        """The free vertices' SPD Laplacian (k, k) csr and right-hand side (k, 2) for the edge
        ``weights`` (e,), in the order of ``self.table.edges``."""
        e0, e1 = self.table.edges[:, 0], self.table.edges[:, 1]
        W = sp.csr_matrix((np.r_[weights, weights], (np.r_[e0, e1], np.r_[e1, e0])), shape=(self.n, self.n))
        L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        return L[self.free][:, self.free], -(L[self.free][:, self.pinned] @ self.pinned_xy)

    def solve(self, weights):
        """Planar positions (n, 2) for the edge ``weights`` (e,)."""
        X = np.empty((self.n, 2))
        X[self.pinned] = self.pinned_xy
        X[self.free] = one_solve(*self.system(weights))
        return X


def lift_to_sphere(X, cap, theta):
    """Planar Tutte positions → unit sphere, the pinned unit circle at polar angle ``theta``.

    The bulk (inside the circle) goes by inverse stereographic projection from +z, the cap
    vertices by gnomonic projection around +z, which keeps straight triangles straight
    (great-circle edges), so the cap's long thin triangles cannot turn over.
    """
    S = inverse_stereographic(X, 1.0 / np.tan(theta / 2))
    if len(cap):
        P = np.column_stack([np.tan(theta) * X[cap], np.ones(len(cap))])
        S[cap] = P / np.linalg.norm(P, axis=1, keepdims=True)
    return S


# Height re-lifts are for a few slivers: a lift with more flipped triangles has a worse problem
# (the single-face pin on the horse flips 3,117, crowded to planar areas of 1e-28). The region
# grows by these many edge rings until the heights are found, up to a size; HiGHS gets an
# iteration cap (a count, not a time, so that the outcome does not depend on the machine).
RELIFT_MOST_FLIPS = 100
RELIFT_RINGS = (0, 1, 2, 4)
RELIFT_MOST_VERTICES = 2000
RELIFT_LP_ITERATIONS = 20000
RELIFT_MARGIN = 1e-6  # of a face's height at the origin, which is of order one


def relift_flips(S, X, F, movable, theta):
    """``S`` (n, 3) from :func:`lift_to_sphere` of ``X`` (n, 2) at ``theta`` with its flipped
    triangles turned back by new heights for a few ``movable`` (n,) bool vertices of the
    stereographically lifted bulk, when there are such heights; otherwise ``S`` unchanged.

    Inverse stereographic projection puts a bulk vertex at ``[X, H]`` scaled onto the sphere,
    with the paraboloid height ``H = (k²|X|² − 1) / 2k``, ``k = cot(θ/2)``. For any heights, a
    triangle's chord keeps the orientation it has in the plane exactly when the plane through
    its three lifted corners meets the height axis on the side that orientation asks for: a
    condition linear in the heights. A long thin triangle hugging the pinned loop (the horse
    split 4:1) can fail it for the paraboloid. A linear program moves the heights of its
    corners, and of edge rings around them when that is not enough, by the least total amount
    that satisfies it on every triangle they touch; each vertex stays on its meridian.
    """
    flipped = _flipped(S, F)
    seed = np.zeros(len(S), dtype=bool)
    seed[F[flipped].ravel()] = True
    seed &= movable
    if not seed.any() or flipped.sum() > RELIFT_MOST_FLIPS:
        return S
    k = 1.0 / np.tan(theta / 2)
    H = (k * k * np.einsum("ij,ij->i", X, X) - 1.0) / (2.0 * k)
    adjacency = vertex_adjacency(len(S), F)
    region = seed
    for rings in np.diff(RELIFT_RINGS, prepend=0):
        for _ in range(rings):
            region = region | ((adjacency @ region.astype(np.float64) > 0) & movable)
        if region.sum() > RELIFT_MOST_VERTICES:
            break
        heights = _relifted_heights(X, F, H, region)
        if heights is not None:
            lifted = np.column_stack([X[region], heights])
            S = S.copy()
            S[region] = lifted / np.linalg.norm(lifted, axis=1, keepdims=True)
            break
    return S


def _relifted_heights(X, F, H, region):
    """Heights (r,) for the ``region`` (n,) bool's vertices closest to ``H`` in total (L1) with
    every triangle touching them oriented as in the plane, or None when there are none."""
    from scipy.optimize import linprog

    faces = F[region[F].any(axis=1)]
    corners = X[faces]  # (m, 3, 2)
    orientation = _orientation(*corners.transpose(1, 0, 2))
    origin = np.zeros_like(corners[:, 0])
    # barycentric coordinates of the origin: the face plane's height there is Σ β_c H_c
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.stack([_orientation(origin, corners[:, 1], corners[:, 2]),
                         _orientation(corners[:, 0], origin, corners[:, 2]),
                         _orientation(corners[:, 0], corners[:, 1], origin)], axis=1) / orientation[:, None]
    if not np.isfinite(beta).all():  # a triangle without area in the plane: no height can help
        return None
    # the lifted chord's orientation is sign(height at origin) · sign(planar orientation): each
    # face needs  sign(o) · Σ β_c H_c ≥ margin
    weight = np.sign(orientation)[:, None] * beta
    scale = np.abs(weight).max(axis=1)  # each row divided by its largest coefficient, for HiGHS
    weight /= scale[:, None]
    index = np.full(len(X), -1)
    members = np.flatnonzero(region)
    index[members] = np.arange(len(members))
    inside = region[faces]
    face_index = np.nonzero(inside)[0]
    r = len(members)
    G = sp.csr_matrix((-weight[inside], (face_index, index[faces[inside]])), shape=(len(faces), r))
    fixed = np.where(inside, 0.0, weight * H[faces]).sum(axis=1)
    identity = sp.identity(r, format="csr")
    # variables: the heights h (r) and their distances t (r) from H: t ≥ |h − H|
    A_ub = sp.vstack([sp.hstack([G, sp.csr_matrix((len(faces), r))]), sp.hstack([identity, -identity]),
                      sp.hstack([-identity, -identity])]).tocsr()
    b_ub = np.concatenate([fixed - RELIFT_MARGIN / scale, H[members], -H[members]])
    result = linprog(np.r_[np.zeros(r), np.ones(r)], A_ub=A_ub, b_ub=b_ub, bounds=(None, None), method="highs",
                     options={"maxiter": RELIFT_LP_ITERATIONS})
    return result.x[:r] if result.status == 0 else None


def _orientation(a, b, c):
    """Twice the signed areas (m,) of the planar triangles with corners ``a``, ``b``, ``c`` (m, 2)."""
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _face_pin(F, face):
    """Pin one face to an equilateral triangle: the plain Tutte + stereographic set-up."""
    angles = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    return F[face], np.column_stack([np.cos(angles), np.sin(angles)]), ()


def _extremity_tree(V, F, max_tips=12):
    """Shortest-path tree from a central vertex to the mesh's extremities (farthest points).

    Returns the tree's vertices, or None for a mesh too small to need one.
    """
    n = len(V)
    H = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    length = np.linalg.norm(V[H[:, 0]] - V[H[:, 1]], axis=1)
    graph = sp.csr_matrix((length, (H[:, 0], H[:, 1])), shape=(n, n))
    far = int(np.argmax(dijkstra(graph, indices=0)))
    d_far = dijkstra(graph, indices=far)
    d_other = dijkstra(graph, indices=int(np.argmax(d_far)))
    centre = int(np.argmin(np.maximum(d_far, d_other)))
    distance, parent = dijkstra(graph, indices=centre, return_predecessors=True)
    tips, nearest = [], distance.copy()
    while len(tips) < max_tips:
        tip = int(np.argmax(nearest))
        if tips and nearest[tip] < 0.35 * distance.max():
            break
        tips.append(tip)
        nearest = np.minimum(nearest, dijkstra(graph, indices=tip))
    tree = {centre}
    for tip in tips:
        v = tip
        while v != centre and v not in tree:
            tree.add(v)
            v = parent[v]
    return np.fromiter(tree, dtype=np.int64)


class _FaceRegions:
    """Face-subset queries on a closed manifold mesh, from its edge table built once.

    Every edge of a closed manifold has exactly two faces; a subset of faces (a boolean mask
    (m,)) sees an edge as interior when both are in it and as boundary when one is.
    """

    def __init__(self, F):
        self.F = F
        table = edge_table(F)
        self.edges = table.edges
        # The two faces of each edge (its two half-edges, corners 3f + k, sorted by edge).
        self.edge_faces = np.argsort(table.face_edge.ravel(), kind="stable").reshape(-1, 2) // 3
        self.n = int(F.max()) + 1

    def interior(self, faces):
        """Edges (e,) with both faces in the subset."""
        return faces[self.edge_faces[:, 0]] & faces[self.edge_faces[:, 1]]

    def boundary(self, faces):
        """Edges (e,) with one face in the subset."""
        return faces[self.edge_faces[:, 0]] ^ faces[self.edge_faces[:, 1]]

    def largest_component(self, faces):
        """Mask of the largest edge-connected component of the subset."""
        from scipy.sparse.csgraph import connected_components

        index = np.flatnonzero(faces)
        position = np.full(len(faces), -1)
        position[index] = np.arange(len(index))
        pairs = position[self.edge_faces[self.interior(faces)]]
        A = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 1], pairs[:, 0])), shape=(len(index), len(index)))
        _, label = connected_components(A, directed=False)
        keep = np.zeros(len(faces), dtype=bool)
        keep[index[label == np.argmax(np.bincount(label))]] = True
        return keep

    def pinched(self, faces):
        """Vertices where the subset's faces form more than one fan (joined at the vertex only).

        Around a vertex the faces of a closed manifold form one cycle; the subset's faces there
        form arcs, and each arc of k faces has k − 1 interior edges at the vertex (a whole
        cycle: k faces, k edges). So faces − interior edges counts the open fans.
        """
        face_count = np.bincount(self.F[faces].ravel(), minlength=self.n)
        edge_count = np.bincount(self.edges[self.interior(faces)].ravel(), minlength=self.n)
        return face_count - edge_count > 1

    def spanning(self, faces):
        """Faces of the subset with an interior edge joining two of its boundary vertices (a
        chord): on the sphere such a triangle would wrap the wrong way round."""
        on_loop = np.zeros(self.n, dtype=bool)
        on_loop[self.edges[self.boundary(faces)].ravel()] = True
        chords = self.interior(faces) & on_loop[self.edges[:, 0]] & on_loop[self.edges[:, 1]]
        spans = np.zeros(len(faces), dtype=bool)
        spans[self.edge_faces[chords].ravel()] = True
        return spans & faces


def _is_disk(F, n):
    from .topology import boundary_loops, vertex_fan_counts

    if len(F) == 0:
        return False
    B, loop = boundary_loops(n, F)
    chi = len(np.unique(F)) - len(edge_table(F).edges) + len(F)
    return len(B) > 0 and loop.max() == 0 and chi == 1 and vertex_fan_counts(n, F).max() <= 1


def _split_regions(V, F):
    """Faces of the cap disk (star of an extremity tree, holes filled, pinches removed), or None."""
    n = len(V)
    in_tree = np.zeros(n, dtype=bool)
    in_tree[_extremity_tree(V, F)] = True
    cap = in_tree[F].any(axis=1)
    regions = _FaceRegions(F)
    for _ in range(20):
        if cap.all():
            return None
        cap = ~regions.largest_component(~cap)  # enclosed pieces of the rest join the cap
        pinched = regions.pinched(~cap) | regions.pinched(cap)
        spanning = regions.spanning(~cap)
        if not pinched.any() and not spanning.any():
            return cap if _is_disk(F[cap], n) and _is_disk(F[~cap], n) else None
        cap |= pinched[F].any(axis=1) | spanning
        while spanning.any():  # each chord moved into the cap exposes the next along the loop
            spanning = regions.spanning(~cap)
            cap |= spanning
    return None


def _split_pin(V, F):
    """Split the sphere into two disks along one loop that runs out along every extremity.

    The cap disk is the star of a tree from the centre to the extremities; the rest is the
    bulk. A single pinned face leaves the extremities exponentially crowded (areas below
    1e-16 on the horse, which flips triangles in floating point); with the boundary running
    along every extremity no vertex is far from it. Returns ``(loop vertices, their unit
    circle positions, cap interior vertices)`` or None when no clean split is found.
    """
    cap = _split_regions(V, F)
    if cap is None:
        return None
    n = len(V)
    B, _ = boundary_loops(n, F[~cap])  # oriented as the bulk disk sees it
    successor = np.full(n, -1)
    successor[B[:, 0]] = B[:, 1]
    order = [int(B[0, 0])]
    for _ in range(len(B) - 1):  # walk the one boundary loop (its length, not the mesh's size)
        order.append(int(successor[order[-1]]))
    order = np.asarray(order)
    steps = np.linalg.norm(V[np.roll(order, -1)] - V[order], axis=1)
    # Clockwise: inverse stereographic projection reverses orientation, so the plane holds
    # the bulk's triangles clockwise (as the single-face pin does).
    angle = -2 * np.pi * np.concatenate([[0.0], np.cumsum(steps)[:-1]]) / steps.sum()
    inside = np.setdiff1d(np.unique(F[cap]), order)
    return order, np.column_stack([np.cos(angle), np.sin(angle)]), inside


def initial_embedding(V, F, reweightings=0, gamma=0.25):
    """A bijective map of a closed genus-0 mesh onto the unit sphere.

    Tries one pinned face first; when floating-point crowding flips triangles there (very
    elongated shapes), pins a loop that runs out along the extremities instead.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    reweightings : int
        Area-equalizing re-solves (0 gives the plain Tutte + stereographic map).
    gamma : float
        Exponent of the area ratio applied to the edge weights per re-solve.

    Returns
    -------
    S : (n, 3) float64 unit vectors, report : InitReport
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    area = 0.5 * np.linalg.norm(cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    share = area / area.sum()
    removed = int(np.argmax(area))
    solver = TutteSolver(F, n, *_face_pin(F, removed))
    S, spread, done = _reweighted(F, share, solver, reweightings, gamma, give_up_on_flips=True)
    pin = "face"
    if _flips(S, F):
        split = _split_pin(V, F)
        if split is not None:
            solver = TutteSolver(F, n, *split)
            S, spread, done = _reweighted(F, share, solver, reweightings, gamma)
            pin = "extremity loop"
    return S, InitReport(pin=pin, reweightings=done, log_area_spread=spread, flips=_flips(S, F))


# Σ share·log²(area ratio) below which re-solving stops: areas are within about 1.6× of the
# mesh's on average, and the optimizer evens out the rest faster than another factorization
# costs (a 100k-face bumpy sphere: 13.6 → 8.9 s to a lower final energy, 0.17 after one solve;
# every shared mesh with extremities stays far above it until its last re-solve).
GOOD_SPREAD = 0.25
HEIGHTS = (np.log(1e-5), np.log(np.pi / 2 - 1e-3))  # range of the log polar angle of the pinned loop


def _best_height(spread_at, previous=None, near=0.75):
    """The log polar angle in :data:`HEIGHTS` minimizing ``spread_at`` (to 0.01).

    A re-solve moves the best height a little, so with a ``previous`` one the search runs
    within ``near`` of it first (the armadillo's six lifts: 51 → 41 spread evaluations, the
    horse's seven: 101 → 71), and over the whole range when the best lies on that window's edge.
    """
    def search(low, high):
        return minimize_scalar(spread_at, bounds=(low, high), method="bounded", options={"xatol": 1e-2}).x

    if previous is None:
        return search(*HEIGHTS)
    low, high = max(HEIGHTS[0], previous - near), min(HEIGHTS[1], previous + near)
    t = search(low, high)
    if (t - low < 0.02 and low > HEIGHTS[0]) or (high - t < 0.02 and high < HEIGHTS[1]):
        t = search(*HEIGHTS)
    return t


def _reweighted(F, share, solver, reweightings, gamma, give_up_on_flips=False):
    """Solve, lift, and re-solve with area-ratio weights (at most ``reweightings`` times, and no
    more once a bijective map's spread is below ``GOOD_SPREAD``); the best bijective map found.
    When none of the lifts is bijective, the last accepted one's slivers get new heights
    (:func:`relift_flips`): a last resort, since a relifted sliver is barely valid, which the
    optimizer pays for (the horse, whose first lift is bijective, would need 96 iterations from
    a relifted later one instead of 39).

    Returns ``(S, spread, re-solves done)``; ``S`` has flips only when no bijective map was
    found (with ``give_up_on_flips``, as soon as the plain map flips, without a relift).
    """
    height = [None]  # the last lift's best height

    def lift(X):
        """Best height of the pinned loop on the sphere (a Möbius dilation of the bulk)."""
        def spread_at(t):
            return _log_area_spread(lift_to_sphere(X, solver.cap, np.exp(t)), F, share)[0]

        height[0] = _best_height(spread_at, height[0])
        S = lift_to_sphere(X, solver.cap, np.exp(height[0]))
        return S, *_log_area_spread(S, F, share)

    weights = np.ones(len(solver.table.edges))
    X = solver.solve(weights)
    S, spread, log_ratio = lift(X)
    lifted = (X, np.exp(height[0]))  # the accepted map's planar positions and loop height
    best = (S, spread) if _flips(S, F) == 0 else None
    if best is None and give_up_on_flips:
        return S, spread, 0
    step = gamma
    face_edges = solver.table.face_edge.ravel()
    edge_faces = np.bincount(face_edges, minlength=len(weights))
    done = 0
    while done < reweightings and (best is None or best[1] >= GOOD_SPREAD):
        done += 1
        edge_log_ratio = np.bincount(face_edges, weights=np.repeat(log_ratio, 3), minlength=len(weights)) / edge_faces
        trial_weights = weights * np.exp(step * np.clip(edge_log_ratio, -20.0, 20.0))
        trial_weights /= np.exp(np.mean(np.log(trial_weights)))
        X = solver.solve(trial_weights)
        trial, trial_spread, trial_log_ratio = lift(X)
        if trial_spread < spread:
            S, spread, log_ratio, weights = trial, trial_spread, trial_log_ratio, trial_weights
            lifted = (X, np.exp(height[0]))
            step = min(1.5 * step, 1.0)
            if _flips(S, F) == 0 and (best is None or spread < best[1]):
                best = (S, spread)
        else:
            step *= 0.5
    if best is not None:
        return (*best, done)
    movable = np.ones(solver.n, dtype=bool)  # the stereographically lifted vertices
    movable[solver.pinned] = False
    movable[solver.cap] = False
    S = relift_flips(S, lifted[0], F, movable, lifted[1])
    return S, _log_area_spread(S, F, share)[0], done


def _flipped(S, F):
    """Triangles (m,) bool whose chord turns away from the origin (or has no area)."""
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    return np.einsum("ij,ij->i", a, cross(b, c)) <= 0


def _flips(S, F):
    return int(_flipped(S, F).sum())
