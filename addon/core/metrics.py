"""Error and rate figures, exactly as DESIGN §Metrics defines them (one place for all callers)."""

import numpy as np


def bbox_diagonal(V):
    """``d``: the bounding-box diagonal of ``V`` (n, 3)."""
    V = np.asarray(V, dtype=np.float64)
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def vertex_errors(V, V_decoded):
    """Summary of per-vertex errors ``e_i = ‖v_i − v'_i‖`` against the original ``V`` (n, 3).

    Returns
    -------
    dict with ``mse = Σe²/N``, ``psnr_seed = 10·log10(N / Σe²)``, ``psnr = 20·log10(d / √mse)``,
    ``max_error`` and ``rms_over_d``; the PSNRs are ``inf`` for an exact decode.
    """
    V = np.asarray(V, dtype=np.float64)
    e2 = np.sum((V - np.asarray(V_decoded, dtype=np.float64)) ** 2, axis=1)
    n, total = len(V), float(e2.sum())
    mse = total / n
    d = bbox_diagonal(V)
    with np.errstate(divide="ignore"):
        psnr_seed = float(10 * np.log10(n / total)) if total > 0 else float("inf")
        psnr = float(20 * np.log10(d / np.sqrt(mse))) if mse > 0 else float("inf")
    return {"mse": mse, "psnr_seed": psnr_seed, "psnr": psnr, "max_error": float(np.sqrt(e2.max())),
            "rms_over_d": float(np.sqrt(mse) / d)}


def bits_per_vertex(n_bytes, n_vertices):
    """``bpv = 8·bytes / N``."""
    return 8.0 * n_bytes / n_vertices


def sequence_errors(frames, decoded):
    """Errors of a decoded sequence (T, n, 3) against the original.

    Returns
    -------
    dict with ``psnr`` (pooled mse over every vertex of every layer, ``d`` of the first layer),
    ``kg_error`` = 100·‖A − A'‖_F / ‖A − Ā‖_F with ``Ā`` each layer's centroid, and
    ``psnr_per_layer`` (each layer against its own ``d``).
    """
    A = np.asarray(frames, dtype=np.float64)
    D = np.asarray(decoded, dtype=np.float64)
    e2 = np.sum((A - D) ** 2, axis=2)  # (T, n)
    spread = float(np.sum((A - A.mean(axis=1, keepdims=True)) ** 2))
    with np.errstate(divide="ignore"):
        psnr = float(20 * np.log10(bbox_diagonal(A[0]) / np.sqrt(e2.mean()))) if e2.any() else float("inf")
        per_layer = [vertex_errors(a, b)["psnr"] for a, b in zip(A, D)]
    return {"psnr": psnr, "kg_error": float(100 * np.sqrt(e2.sum() / spread)) if spread > 0 else 0.0,
            "psnr_per_layer": per_layer, "max_error": float(np.sqrt(e2.max()))}


def bits_per_vertex_frame(n_bytes, n_vertices, n_layers):
    """``bpvf = 8·bytes / (N·T)``."""
    return 8.0 * n_bytes / (n_vertices * n_layers)
