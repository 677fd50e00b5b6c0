"""Integer vertex positions predicted from their decoded neighbours, for an intra layer, and an
inter layer's vertex residual ints predicted from their neighbours' (format versions 18 and 19).

A mesh's positions are smooth along the surface, so a position quantized to integers is sent as
its difference to a prediction from positions already decoded (format version 11; Touma and
Gotsman's parallelogram rule, as in Draco). The decoder works in *ticks*, each a vectorized step
over many vertices: breadth-first levels from vertex 0, each level in two ticks — first its
vertices that close a parallelogram over a triangle of lower levels, then the rest. A vertex is
predicted by the rounded mean of ``a + b − c`` over every triangle ``(v, a, b)`` whose corners
``a``, ``b`` and the corner ``c`` across the edge ``ab`` were decoded at earlier ticks, or, with
no such triangle, by the rounded mean of its neighbours decoded at earlier ticks (a lower level
always has one); level 0 (vertex 0, and any vertex it does not reach) is predicted by 0. Every
step is integer arithmetic, so every decoder gets the same values. Elastic cow's rest layer at
its intra quarter step: 5.1 KB where the image and vertex residuals took 8.0.

What a temporal prediction misses is smooth along the surface too: at gltfpack's psnr, the
elastic cow's vertex residual ints correlate with their neighbours' mean at 0.53–0.83. The same
ticks give an inter layer's ints as their difference to ``w/8`` of the rounded mean of the
neighbours decoded at earlier ticks (2.44 of them on average): the cow's stream at that psnr
takes 149,994 bytes instead of 159,363 (format version 18). From version 19 "earlier" is by
colour instead (:func:`coloured_means`): the ticks are the classes of a greedy colouring, so every
edge has an earlier end (three earlier neighbours a vertex on average, 21 % of the cow's
vertices none) and the decoder takes 6 ticks instead of the 61 levels' on the cow. Rate control on the
cow at 53.7 / 65.8 / 79.8 dB: 30,578 → 30,543, 74,647 → 73,706 and 149,994 → 148,526 bytes; the
cactus at 55.4 / 67.5 dB 15,120 → 14,912 and 24,193 → 24,234. A parallelogram would add three
neighbours' noise instead of averaging it.
"""

import numpy as np

from .topology import graph_levels, greedy_colouring, opposite_corners, vertex_adjacency

MAX_MAGNITUDE = 2 ** 36  # |position| and |residual|: sums over 2²² neighbours of 3 of them stay in int64


class ParallelogramPredictor:
    """The ticks and prediction links of the faces ``F`` (m, 3) over ``n`` vertices, whose
    :func:`topology.vertex_adjacency` ``graph`` a caller may have built already."""

    def __init__(self, n, F, graph=None):
        F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
        graph = vertex_adjacency(n, F) if graph is None else graph
        level = graph_levels(graph, 0)
        self.levels = int(level.max(initial=0))
        v, a, b = F.ravel(), F[:, [1, 2, 0]].ravel(), F[:, [2, 0, 1]].ravel()  # a face's corners after v
        across = opposite_corners(F, n, partial=True)
        c = np.where(across >= 0, v[np.maximum(across, 0)], -1)  # the corner across edge ab (−1: none)
        below = lambda u: (u >= 0) & (level[np.maximum(u, 0)] < level[v])  # noqa: E731
        early = np.zeros(n, dtype=bool)
        early[v[below(a) & below(b) & below(c)]] = True
        self.tick = np.where(level > 0, 2 * level - early, 0)
        before = lambda u: (u >= 0) & (self.tick[np.maximum(u, 0)] < self.tick[v])  # noqa: E731
        closes = before(a) & before(b) & before(c)
        self.parallelograms = _Links(v[closes], np.stack([a, b, c], axis=1)[closes], self.tick)
        i, j = np.repeat(np.arange(n), np.diff(graph.indptr)), graph.indices
        has_parallelogram = np.bincount(v[closes], minlength=n) > 0
        mean = (self.tick[j] < self.tick[i]) & ~has_parallelogram[i]
        self.neighbours = _Links(i[mean], j[mean][:, None], self.tick)
        self._ticks = _Ticks(self.tick)

    def _add_predictions(self, q, target, ticks=None):
        """Add to ``target`` (n, 3) the prediction from ``q`` of every vertex of ``ticks`` (a
        slice of ticks; None: all), which needs every position decoded before them in ``q``."""
        _add_means(self.parallelograms, lambda ends: q[ends[:, 0]] + q[ends[:, 1]] - q[ends[:, 2]], target, 8, ticks)
        _add_means(self.neighbours, lambda ends: q[ends[:, 0]], target, 8, ticks)

    def residuals(self, q):
        """``q`` (n, 3) int64 minus its prediction, every vertex at once (the encoder has them all)."""
        prediction = np.zeros_like(q)
        self._add_predictions(q, prediction)
        return q - prediction

    def positions(self, residuals):
        """Inverse of :meth:`residuals`, tick by tick; ValueError if a position would pass
        ``MAX_MAGNITUDE`` (only a hostile stream's residuals get there)."""
        return self._ticks.undo(residuals, self._add_predictions, "position")


class NeighbourMeans:
    """An inter layer's vertex ints against ``w``/8 of the rounded mean of each vertex's
    neighbours in ``graph`` (n × n adjacency) of an earlier ``tick`` (n,): in format version
    18 the ticks of :class:`ParallelogramPredictor`, from 19 :func:`coloured_means`'."""

    def __init__(self, graph, tick):
        i, j = np.repeat(np.arange(graph.shape[0]), np.diff(graph.indptr)), graph.indices
        earlier = tick[j] < tick[i]
        self.links = _Links(i[earlier], j[earlier][:, None], tick)
        self._ticks = _Ticks(tick)

    def residuals(self, q, weights):
        """For each ``w`` of ``weights`` (eighths), ``q`` (n, 3) int64 minus ``w``/8 of the
        rounded mean of its earlier neighbours': a list of (n, 3)."""
        vertices, total, count = _link_sums(self.links, lambda ends: q[ends[:, 0]])
        residuals = []
        for eighths in weights:
            residual = q.copy()
            residual[vertices] -= _scaled_means(total, count, eighths)
            residuals.append(residual)
        return residuals

    def undo(self, residuals, eighths):
        """Inverse of :meth:`residuals`, tick by tick (ValueError as
        :meth:`ParallelogramPredictor.positions`)."""
        return self._ticks.undo(residuals, lambda q, target, ticks: _add_means(
            self.links, lambda ends: q[ends[:, 0]], target, eighths, ticks), "vertex int")


def coloured_means(graph, max_rounds):
    """The :class:`NeighbourMeans` of format version 19 over a mesh's ``graph`` (its
    :func:`topology.vertex_adjacency`), whose ticks are the colours of
    :func:`topology.greedy_colouring`; None if the colouring takes more than ``max_rounds`` rounds."""
    colour = greedy_colouring(graph, max_rounds)
    return None if colour is None else NeighbourMeans(graph, colour)


class _Ticks:
    """The vertices in order of their ``tick`` (n,), to undo a prediction tick by tick."""

    def __init__(self, tick):
        self.order = np.argsort(tick, kind="stable")
        self.ends = np.searchsorted(tick[self.order], np.arange(tick.max(initial=0) + 1), "right")

    def undo(self, residuals, add_predictions, what):
        """``residuals`` (n, 3) plus their predictions, each tick's from the ticks before it:
        ``add_predictions(q, target, ticks)`` adds to ``target`` the prediction from ``q`` of
        the vertices of ``ticks`` (a slice). ValueError past ``MAX_MAGNITUDE``."""
        if len(residuals) and np.abs(residuals).max() > MAX_MAGNITUDE:
            raise ValueError(f"{what} residuals beyond ±{MAX_MAGNITUDE}")
        q = residuals.copy()
        for tick, (start, end) in enumerate(zip(self.ends[:-1], self.ends[1:]), start=1):
            add_predictions(q, q, slice(tick, tick + 1))
            if end > start and np.abs(q[self.order[start:end]]).max() > MAX_MAGNITUDE:
                raise ValueError(f"{what}s beyond ±{MAX_MAGNITUDE}")
        return q


def _link_sums(links, value, ticks=None):
    """The vertices (g,) of ``ticks`` (a slice; None: all) that have links, the sums (g, 3) of
    ``value(ends)`` over each one's links, and their counts (g,)."""
    groups = slice(None) if ticks is None else slice(links.tick_groups[ticks.start], links.tick_groups[ticks.stop])
    vertices, first, count = links.vertex[groups], links.first[groups], links.count[groups]
    if not len(vertices):
        return vertices, np.zeros((0, 3), dtype=np.int64), count
    rows = slice(first[0], first[-1] + count[-1])
    return vertices, np.add.reduceat(value(links.ends[rows]), first - first[0], axis=0), count


def _scaled_means(total, count, eighths):
    """``eighths``/8 of the rounded means ``total / count`` (g, 3), in integers."""
    return (2 * eighths * total + 8 * count[:, None]) // (16 * count[:, None])


def _add_means(links, value, target, eighths, ticks=None):
    """Add to ``target`` (n, 3) ``eighths``/8 of the rounded mean of ``value(ends)`` over each
    vertex's links, for the vertices of ``ticks`` (a slice; None: all)."""
    vertices, total, count = _link_sums(links, value, ticks)
    target[vertices] += _scaled_means(total, count, eighths)


class _Links:
    """Prediction links (rows of ``ends``) grouped by the vertex they predict, the vertices in
    order of their ``tick`` (n,), then of number: ``vertex`` (g,) has the links
    ``first:first + count``, and the vertices of tick t are ``tick_groups[t]:tick_groups[t + 1]``."""

    def __init__(self, vertex, ends, tick):
        order = np.lexsort((vertex, tick[vertex]))
        vertex, self.ends = vertex[order], ends[order]
        self.first = np.flatnonzero(np.diff(vertex, prepend=-1))
        self.vertex = vertex[self.first]
        self.count = np.diff(np.append(self.first, len(vertex)))
        self.tick_groups = np.searchsorted(tick[self.vertex], np.arange(tick.max(initial=0) + 2))
