"""Handle editing (mode 1): a wavelet network learns how the handles move, its prediction over
the region of interest gives the first local rotations, and Laplacian editing produces each
layer ``t = k / K`` with the handles at ``rest + t · (target − rest)``."""

import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from .laplacian_editing import LaplacianEditor
from .metrics import bbox_diagonal
from .mother_wavelets import FAMILIES
from .threads import one_blas_thread
from .wavelet_network import farthest_points, fit_network

MAX_TRAINING_POINTS = 200  # handles beyond this are farthest-point subsampled for training
DEFAULT_ROI_RADIUS = 0.25  # × bounding-box diagonal, when no region of interest is given


def grow_region(V, F, seeds, radius):
    """Vertices within edge-path distance ``radius`` of any seed (sorted indices)."""
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    lengths = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    graph = sp.csr_matrix((lengths, (E[:, 0], E[:, 1])), shape=(len(V), len(V)))
    distance = dijkstra(graph, directed=False, indices=np.asarray(seeds), min_only=True, limit=radius)
    return np.flatnonzero(np.isfinite(distance))


class HandleDeformer:
    """The parts shared by every layer: region, factorized editor, trained network.

    Parameters
    ----------
    V, F : rest mesh
    handles : (h,) int         vertices whose targets are given
    targets : (h, 3) float     where the handles go at the last layer
    roi : (r,) int or None     region of interest (None: grown from the handles)
    units : int                wavelet-network hidden units (0: no network, identity rotations first)
    network : WaveletNetwork   trained already (a stream's): used instead of training one
    start : str or None        'network' or 'identity' start of the rotations; None: the one with
                               the lower editing energy on the last layer
    """

    @one_blas_thread
    def __init__(self, V, F, handles, targets, roi=None, roi_radius=DEFAULT_ROI_RADIUS, units=15,
                 families=FAMILIES, rotation_iterations=3, network=None, start=None):
        started = time.perf_counter()
        self.V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        n = len(self.V)
        self.handles = np.asarray(handles, dtype=np.int64)
        self.targets = np.asarray(targets, dtype=np.float64)
        if len(self.handles) == 0:
            raise ValueError("no handle vertices: put the vertices to move in the 'OW Handles' group")
        if self.handles.min() < 0 or self.handles.max() >= n or len(np.unique(self.handles)) != len(self.handles):
            raise ValueError("handle indices must be distinct vertices of the mesh")
        if self.targets.shape != (len(self.handles), 3) or not np.isfinite(self.targets).all():
            raise ValueError(f"need one finite target per handle ({len(self.handles)}), got {self.targets.shape}")
        if start not in (None, "network", "identity") or (start == "network" and network is None):
            raise ValueError(f"the rotations start from the network (given one) or the identity, not '{start}'")
        d = bbox_diagonal(self.V)
        if roi is None:
            roi = grow_region(self.V, F, self.handles, roi_radius * d) if roi_radius < 1 else np.arange(n)
        self.roi = np.union1d(np.asarray(roi, dtype=np.int64), self.handles)
        self.fixed = np.setdiff1d(np.arange(n), self.roi)
        self.editor = LaplacianEditor(self.V, F, np.concatenate([self.handles, self.fixed]))
        self.iterations = rotation_iterations
        self.start, self.start_energies, self._last_layer = start or "identity", None, None
        if network is None and units and start is None:
            train = (farthest_points(self.V[self.handles], MAX_TRAINING_POINTS)
                     if len(self.handles) > MAX_TRAINING_POINTS else np.arange(len(self.handles)))
            displacement = self.targets - self.V[self.handles]
            network = fit_network(self.V[self.handles][train], displacement[train], units=units, families=families,
                                  holdout=0.25)
        self.network = network
        if network is not None:
            self.prediction = network(self.V[self.roi])
        if start is None and network is not None:
            # Keep the network's start only where it leads to a lower editing energy than the
            # identity start (decided once, on the last layer): with few scattered handles the
            # network can predict the motion between them worse than no guess at all.
            last = np.concatenate([self.targets, self.V[self.fixed]])
            solved = {"network": self.editor.solve(last, self._guide(1.0, last), self.iterations),
                      "identity": self.editor.solve(last, None, self.iterations)}
            self.start_energies = {start: self.editor.energy(X) for start, X in solved.items()}
            self.start = min(self.start_energies, key=lambda start: (self.start_energies[start], start != "network"))
            self._last_layer = solved[self.start]  # layer(1.0) is this solve again
        self.setup_seconds = time.perf_counter() - started

    def _guide(self, t, constrained_targets):
        """The network's prediction at ``t``, bent to meet every constraint exactly."""
        guide = self.V.copy()
        guide[self.roi] += t * self.prediction
        return guide + self.editor.interpolate(constrained_targets - guide[self.editor.constrained])

    @one_blas_thread
    def layer(self, t):
        """Positions (n, 3) of the layer at ``t`` in [0, 1], and its report."""
        started = time.perf_counter()
        handle_targets = self.V[self.handles] + t * (self.targets - self.V[self.handles])
        constrained_targets = np.concatenate([handle_targets, self.V[self.fixed]])
        if t == 1.0 and self._last_layer is not None:
            X = self._last_layer.copy()
        else:
            guide = self._guide(t, constrained_targets) if self.start == "network" else None
            X = self.editor.solve(constrained_targets, guide, self.iterations)
        report = {"t": t, "seconds": time.perf_counter() - started, "start": self.start,
                  "feature_alignment_error": float(np.linalg.norm(X[self.handles] - handle_targets, axis=1).sum()),
                  "fixed_distortion": float(np.linalg.norm(X[self.fixed] - self.V[self.fixed], axis=1).max(initial=0.0))}
        if self.network is not None:
            predicted = self.V[self.handles] + t * self.network(self.V[self.handles])
            report["network_alignment_error"] = float(np.linalg.norm(predicted - handle_targets, axis=1).sum())
        return X, report
