"""The PCA peer (Alexa & Müller 2000): mean shape plus k principal shapes and their weights.

Bytes: the mean and each basis vector quantized to ``bits`` over its own range, the weights as
float32, all packed with LZMA like our own streams' integer blocks (2-byte literal settings:
2.4–4.3 % fewer bytes than preset 6 on the cow and the cactus); connectivity is not counted.
"""

import numpy as np

from addon.core.metrics import bits_per_vertex_frame, sequence_errors
from addon.core.varint import pack

COMPONENTS = (2, 4, 6, 8, 12, 16, 24)


def _quantized(values, bits):
    """``values`` rounded to ``bits`` over their range, and the bytes that store them."""
    lo, hi = float(values.min()), float(values.max())
    scale = (hi - lo) / (2 ** bits - 1) or 1.0
    q = np.rint((values - lo) / scale).astype(np.uint16 if bits <= 16 else np.uint32)
    return q * scale + lo, q.tobytes() + np.array([lo, scale]).tobytes()


def pca_points(frames, F, bits=12, components=COMPONENTS):
    T, n = frames.shape[:2]
    A = frames.reshape(T, -1)
    mean = A.mean(axis=0)
    U, s, Vt = np.linalg.svd(A - mean, full_matrices=False)
    points = []
    for k in components:
        if k > min(T, 3 * n):
            continue
        mean_q, raw = _quantized(mean, 16)
        basis = []
        for row in Vt[:k]:
            row_q, row_raw = _quantized(row, bits)
            basis.append(row_q)
            raw += row_raw
        basis = np.array(basis)
        weights = ((A - mean_q) @ basis.T @ np.linalg.inv(basis @ basis.T)).astype(np.float32)
        raw += weights.tobytes()
        size = len(pack(raw, width=2))  # mostly uint16
        decoded = (mean_q + weights.astype(np.float64) @ basis).reshape(T, n, 3)
        errors = sequence_errors(frames, decoded)
        points.append({"peer": f"PCA {k} components", "components": k, "bytes": size,
                       "bpvf": bits_per_vertex_frame(size, n, T), "psnr": errors["psnr"], "kg_error": errors["kg_error"]})
    return points
