"""The handles of the sequence codec's handle-predicted layers: which vertices they are, the
prediction a layer's handle offsets give (by Laplacian editing or by interpolation), what that
prediction costs a decoder, and the ``HNDL`` chunk's lists of them.
"""

import numpy as np

from . import handle_interpolation, model_layers, rice, varint
from .laplacian_editing import LaplacianEditor
from .owv_stream import OwvError
from .threads import in_background
from .wavelet_network import farthest_points

HANDLE_FRACTION = 0.01  # handles per vertex for handle-predicted layers (cactus: 1 % → 68 dB prediction)
MIN_HANDLES, MAX_HANDLES = 16, 4096
# Interpolated layers' handles are farthest points of the rest pose joined by the motion no affine
# map of it explains, that motion scaled to half the rest pose's spread (rate control, elastic cow
# at 53.7 / 65.8 / 79.8 dB: 5.2 / 4.9 / 3.0 % fewer bytes than handles of the rest pose alone)
MOTION_WEIGHT = 0.5
MOTION_DIMENSIONS = 3  # the motion's principal directions the handles spread over
MOTION_VALUES = 1 << 19  # layers × vertices × 3 the motion is read from (at least two; the cow's and cactus's all)
PREDICTION_ITERATIONS = 3  # rotation re-estimations of a handle prediction
HANDLE_KINDS = ("edited", "interpolated")  # the handle predictions a layer tries


def choose_handles(points, fraction):
    """Sorted farthest-point handles (h,) of ``points`` (n, k), or None for none."""
    if not 0 <= fraction <= 0.25:
        raise ValueError(f"the handle fraction must be between 0 and 0.25, not {fraction}")
    count = int(np.clip(round(fraction * len(points)), MIN_HANDLES, MAX_HANDLES))
    if fraction == 0 or count * 4 > len(points):
        return None
    return np.sort(farthest_points(points, count))


def handle_sets(frames, fraction):
    """``{kind: sorted handles (h,)}`` for each of ``HANDLE_KINDS`` of the layers ``frames`` (T, n,
    3), or None for none: edited layers' handles spread evenly over the first layer (an edit
    holds the rest layer's shape at them, all over), interpolated ones' over
    :func:`handle_space` (the field corrects the linear prediction, which misses most where the
    motion is least affine)."""
    frames = np.asarray(frames, dtype=np.float64)
    edited = choose_handles(frames[0], fraction)
    if edited is None:
        return None
    return {"edited": edited, "interpolated": choose_handles(handle_space(frames), fraction)}


def handle_space(frames):
    """Points (n, 3 + MOTION_DIMENSIONS) whose farthest points are the handles of ``frames`` (T, n, 3).

    The first layer's positions, and each vertex's motion over (up to ``MOTION_VALUES``, evenly
    spaced) layers less the affine map of the first layer that fits each layer best, along its
    principal directions and scaled to ``MOTION_WEIGHT`` of the first layer's RMS distance from
    its centroid. A layer's linear prediction follows affine motion; what the handles correct
    is the rest (an elastic jiggle), so more of them go where more of it is. Without such
    motion: the first layer's positions alone.
    """
    frames = np.asarray(frames, dtype=np.float64)
    rest = frames[0]
    n = len(rest)
    picked = np.unique(np.linspace(0, len(frames) - 1, max(2, min(len(frames), MOTION_VALUES // (3 * n)))).round())
    layers = frames[picked.astype(np.int64)].transpose(1, 0, 2).reshape(n, -1)  # (n, 3 · picked)
    basis = np.linalg.qr(np.column_stack([rest - rest.mean(axis=0), np.ones(n)]))[0]  # of the affine maps
    motion = layers - basis @ (basis.T @ layers)  # centred too: the constant is an affine map
    _, directions = np.linalg.eigh(motion.T @ motion)
    motion = motion @ directions[:, ::-1][:, :MOTION_DIMENSIONS]  # its principal coordinates
    spread, size = (np.sqrt(np.mean(np.sum(x ** 2, axis=1))) for x in (rest - rest.mean(axis=0), motion))
    if not size > 1e-9 * spread:
        return rest
    return np.hstack([rest, motion * (MOTION_WEIGHT * spread / size)])


def handle_ladder(most):
    """The handle shares rate control tries, ascending: 1 %, doubling while below ``most``, then
    ``most`` itself (``(0.0,)``: no handles)."""
    if not 0 <= most <= 0.25:
        raise ValueError(f"the handle fraction must be between 0 and 0.25, not {most}")
    ladder = [HANDLE_FRACTION]
    while ladder[-1] < most:
        ladder.append(2 * ladder[-1])
    return tuple(ladder[:-1] + [most])


def handle_work(n, layers, groups):
    """Vertex solves of ``layers`` handle-predicted layers over ``groups`` editors (each
    editor's factorization counted as two solves)."""
    return model_layers.solve_cost(n) * (layers * (PREDICTION_ITERATIONS + 1) + 2 * groups)


def solve_budget_problem(n, models, edited_groups):
    """Why a decoder would refuse the model-coded layers ``models`` together with handle-predicted
    layers predicted from ``edited_groups`` (one group per such layer), or None."""
    work = handle_work(n, len(edited_groups), len(set(edited_groups)))
    return model_layers.budget_problem(n, models, work)


class HandlePredictor:
    """Predictions from handle offsets, by Laplacian editing or interpolation, with the
    factorized editor and the interpolation system of the current group (layers come group by
    group, so an earlier group's are dropped). ``handles``: {kind of ``HANDLE_KINDS``: its
    handles (h,)}. ``cache``: a dict they are kept in, by kind, handles and rest layer, for an
    encode's two passes (with and without image layers) to share: their intra layers are the
    same when they send predicted positions."""

    def __init__(self, handles, faces, cache=None):
        self.handles, self.faces = handles, faces
        self.group, self.editor = None, None
        self.cache = {} if cache is None else cache

    def _kept(self, kind, rest, make):
        """The cached ``make()`` of ``kind`` for ``rest``; one per kind, plus the last one made
        (which may be the other pass's)."""
        handles = self.handles["edited" if kind == "editor" else "interpolated"]
        key = (kind, handles.tobytes(), rest.tobytes())
        if key not in self.cache:
            for old in [old for old in self.cache if old[0] == kind][:-1]:
                del self.cache[old]
            self.cache[key] = make()
        return self.cache[key]

    def interpolation(self, rest, strict=False):
        """The :class:`handle_interpolation.HandleInterpolation` of the group whose rest layer
        is ``rest`` (n, 3); ValueError when there is none."""
        def make():
            try:
                return handle_interpolation.HandleInterpolation(rest, self.handles["interpolated"], strict)
            except ValueError as error:
                return error
        made = self._kept("interpolation strict" if strict else "interpolation", np.asarray(rest), make)
        if isinstance(made, ValueError):
            raise made
        return made

    def interpolate(self, group, rest, linear, offsets, step):
        """``linear`` (n, 3) plus the field interpolating ``offsets · step`` at the handles over
        ``rest`` (``group`` only matches :meth:`predict`'s call)."""
        return linear + self.interpolation(rest).field(offsets * step)

    def prepare(self, group, rest):
        """Start factorizing the editor of ``group``, whose rest layer is ``rest`` (n, 3), on a
        worker thread: the group's first handle trial then rarely waits for it (armadillo bend:
        the 0.18-s factorization hides behind the coding of the layers before its one trial)."""
        self.group = group
        rest = np.array(rest, dtype=np.float64)
        self.editor = self._kept("editor", rest, lambda: in_background(LaplacianEditor, rest, self.faces,
                                                                              self.handles["edited"]))

    def predict(self, group, rest, linear, offsets, step):
        """``rest`` (n, 3) deformed so the handles sit at ``linear[handles] + offsets · step``.

        Raises ValueError or RuntimeError when ``rest`` cannot be edited (collapsed triangles).
        """
        if group != self.group:
            self.prepare(group, rest)
        targets = linear[self.handles["edited"]] + offsets * step
        return self.editor.result().solve(targets, iterations=PREDICTION_ITERATIONS)


def handles_payload(handles, edited, interpolated):
    """The HNDL payload: the handles ``handles`` (see :func:`handle_sets`) of the kinds the
    stream uses (``edited``: any edited layer; ``interpolated``: any interpolated one), one list
    when it serves both."""
    used = [handles[kind] for kind, use in (("edited", edited), ("interpolated", interpolated)) if use]
    if len(used) == 2 and np.array_equal(*used):
        used = used[:1]
    return b"".join(pack_handle_set(h) for h in used)


def pack_handle_set(handles):
    """Sorted handles (h,) as their count and the length of the Rice code of the gaps between
    them (varints), then that code (format version 17; before, :func:`model_layers.pack_indices`):
    the elastic cow's 232 handles take 152 bytes instead of 209."""
    gaps = (np.diff(handles, prepend=-1) - 1).astype(np.uint64)
    coded = rice.encode(gaps, rice.best_k(gaps)[0])
    return varint.encode([len(handles), len(coded)]) + coded


def read_handle_set(r, n):
    """Sorted handles (h,) from :func:`pack_handle_set`'s bytes at ``r`` (an ``owv_stream.Reader``),
    each below ``n``; OwvError past the payload or the mesh."""
    count, length = r.varint(), r.varint()
    if count > n:
        raise OwvError(f"{r.what} chunk lists {count} vertices, the mesh has {n}")
    try:
        gaps = rice.decode(r.take(length), count)
    except ValueError as error:
        raise OwvError(f"{r.what} chunk: {error}") from None
    if count and gaps.max() >= n:
        raise OwvError(f"{r.what} chunk lists vertex indices out of range")
    handles = np.cumsum(gaps.astype(np.int64) + 1) - 1
    if count and handles[-1] >= n:
        raise OwvError(f"{r.what} chunk lists vertex indices out of range")
    return handles
