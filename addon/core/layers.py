"""Compress a parameterized mesh into progressive layers and measure every layer (DESIGN §Metrics)."""

import numpy as np

from . import compress, wavelet_codec
from .bake import readback_matrix
from .geometry_image import bake_geometry_image
from .metrics import bits_per_vertex, vertex_errors
from .octahedral import sphere_to_square
from .remesh import remesh
from .surface_distance import surface_error
from .threads import one_blas_thread

TARGET_QUANT_BITS = tuple(range(4, 13))  # quantizers rate control tries when none is given


def _layer_figures(V, F, R, positions, prefix_bytes, size, samples):
    figures = {"bytes": prefix_bytes, "bpv": bits_per_vertex(prefix_bytes, len(V))}
    figures.update(vertex_errors(V, R @ positions))
    if samples:
        RV, RF = remesh(positions, size)
        error = surface_error(V, F, RV, RF, samples=samples)
        figures.update(surface_rms_over_d=error["rms_over_d"], surface_hausdorff_over_d=error["hausdorff_over_d"],
                       surface_psnr=error["surface_psnr"])
    return figures


@one_blas_thread
def compress_surface(V, F, S, size=257, keep=compress.DEFAULT_KEEP, quant_bits=None,
                     self_contained=False, target_bpv=None, target_psnr=None, samples=100_000, n_original=None,
                     wavelet=wavelet_codec.WAVELET, progress=None):
    """Bake, wavelet-code and measure a mesh with sphere map ``S``.

    Parameters
    ----------
    V, F, S : the (closed) surface and its sphere map; the first ``n_original`` vertices are
        the user's (default all) and the only ones measured and stored.
    keep : kept percentages, one layer each; ignored when a target is given
    quant_bits : quantizer step = bounding-box diagonal / 2^bits; None: 12 for ``keep`` layers,
        and with a target whichever of ``TARGET_QUANT_BITS`` serves it best (the highest psnr
        within the rate, or the fewest bytes reaching the psnr)
    target_bpv, target_psnr : one layer with the most coefficients under the rate, or the
        fewest reaching the psnr (at the original vertices)
    samples : area-uniform samples per surface for the remesh error (0 skips it)
    wavelet : PyWavelets name of the transform's wavelet
    progress : callable(fraction, message) or None, called before each stage

    Returns
    -------
    encoded : compress.Encoded
    layers : list of dict   per layer: keep, coefficients, bytes (prefix), bpv, mse, psnr_seed,
        psnr, surface_rms_over_d, surface_hausdorff_over_d, surface_psnr
    vertices : list of (n_original, 3) each decoded layer read back at the user's vertices
    """
    notify = progress or (lambda fraction, message: None)
    k = len(V) if n_original is None else n_original
    notify(0.0, f"baking {size}²")
    image = bake_geometry_image(V, F, S, size, k).positions
    R = readback_matrix(S[:k], size)
    mesh = (F, sphere_to_square(S[:k])) if self_contained else None
    V_user = V[:k]
    notify(0.1, "wavelet coding")
    if target_bpv is not None or target_psnr is not None:
        encoded = _encode_for_target(V_user, image, size, quant_bits, mesh, R, target_bpv, target_psnr, wavelet)
    else:
        encoded = compress.encode(V_user, image, size, keep=keep, quant_bits=quant_bits or compress.DEFAULT_QUANT_BITS,
                                  mesh=mesh, wavelet=wavelet)
    decoded = compress.decode(encoded.data, all_layers=True)
    layers = []
    for index, (end, positions) in enumerate(zip(encoded.layer_ends, decoded.layer_positions)):
        notify(0.2 + 0.8 * index / len(encoded.layer_ends), f"measuring layer {index + 1} of {len(encoded.layer_ends)}")
        figures = _layer_figures(V_user, F if k == len(V) else None, R, positions, end, size,
                                 samples if k == len(V) else 0)
        figures["keep"] = encoded.header.keep[index] if target_bpv is None and target_psnr is None else None
        layers.append(figures)
    for figures, count in zip(layers, encoded.layer_counts):
        figures["coefficients"] = count
        figures["quant_bits"] = encoded.quant_bits
    return encoded, layers, [R @ positions for positions in decoded.layer_positions]


def _encode_for_target(V, image, size, quant_bits, mesh, R, target_bpv, target_psnr, wavelet):
    """One-layer stream for a rate or psnr target, with the given quantizer or the best of
    ``TARGET_QUANT_BITS``: the highest vertex psnr within the rate, or the fewest bytes at the psnr."""
    def encode(bits, count):
        return compress.encode(V, image, size, keep=[100.0], quant_bits=bits, mesh=mesh, counts=[count],
                               wavelet=wavelet)

    # A one-layer stream is the empty one plus its layer payload: the header and mesh chunk cost
    # the same bytes whatever the quantizer, so no try needs a full encode.
    empty = len(encode(TARGET_QUANT_BITS[-1], 0).data) - len(wavelet_codec.layer_payload(0, *np.zeros((2, 0), dtype=np.int64)))
    candidates, refusal = [], None
    for bits in (TARGET_QUANT_BITS if quant_bits is None else (quant_bits,)):
        try:
            count, psnr, stream_bytes = _count_for_target(V, image, size, bits, empty, R, target_bpv, target_psnr,
                                                          wavelet)
        except ValueError as error:
            refusal = refusal or error
            continue
        candidates.append((-psnr if target_bpv is not None else stream_bytes, bits, count))
    if not candidates:
        raise refusal
    _, bits, count = min(candidates)
    return encode(bits, count)


def _count_for_target(V, image, size, quant_bits, empty, R, target_bpv, target_psnr, wavelet):
    """Binary search over the number of kept coefficients for a rate or quality target
    (``empty``: the bytes of the stream with no coefficient).

    Returns the count, the vertex psnr it reaches and the stream's bytes.
    """
    lay = wavelet_codec.layout(size, wavelet)
    centre, step = compress.quantizer(V, quant_bits)
    q, order = wavelet_codec.ranked_quantized(wavelet_codec.analyze(image, lay, centre), step)

    def psnr(count):
        vector = np.zeros(lay.count)
        vector[order[:count]] = q[order[:count]] * step
        return vertex_errors(V, R @ wavelet_codec.synthesize(vector, lay, centre))["psnr"]

    def stream_bytes(count):
        return empty + len(wavelet_codec.layer_payload(0, order[:count], q[order[:count]]))

    def meets(count):
        if target_bpv is not None:
            return bits_per_vertex(stream_bytes(count), len(V)) <= target_bpv
        return psnr(count) >= target_psnr

    lo, hi = 0, len(order)
    if target_bpv is not None:  # the largest count within the rate
        if not meets(0):
            raise ValueError(f"{target_bpv} bpv is below what the stream's header alone costs")
        while lo < hi:
            mid = (lo + hi + 1) // 2
            lo, hi = (mid, hi) if meets(mid) else (lo, mid - 1)
        return lo, psnr(lo), stream_bytes(lo)
    if not meets(hi):  # the smallest count reaching the psnr
        best = vertex_errors(V, R @ image)["psnr"]
        raise ValueError(f"{target_psnr} dB psnr is out of reach at this image size (the geometry image itself "
                         f"reaches {best:.1f} dB); use a larger --size")
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if meets(mid) else (mid + 1, hi)
    return lo, psnr(lo), stream_bytes(lo)
