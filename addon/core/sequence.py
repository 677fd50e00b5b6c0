"""A deformation sequence compressed against one parameterization, measured layer by layer."""

import numpy as np

from . import model_layers, rate_control, sequence_codec
from .bake import bake_matrix
from .close_holes import fill_matrix
from .metrics import bits_per_vertex_frame, sequence_errors
from .octahedral import sphere_to_square
from .threads import one_blas_thread


@one_blas_thread
def sequence_encoder(V_work, F_work, S, n_user, size=None):
    """The shared parts of a sequence coder for a (possibly hole-closed) working surface.

    Parameters
    ----------
    V_work, F_work : the closed surface of the rest layer; rows past ``n_user`` are hole fans
    S : (len(V_work), 3) its sphere map
    n_user : vertices of the user's mesh
    size : geometry image side, or None to pick it from the vertex count

    Returns
    -------
    sequence_codec.SequenceEncoder over the user's vertices and faces
    """
    size = size or sequence_codec.image_size_for(n_user)
    B = bake_matrix(S, F_work, size)
    if len(V_work) > n_user:  # fold the fan centres (loop centroids) into the user's columns
        B = B[:, :n_user] + B[:, n_user:] @ fill_matrix(n_user, F_work)
    F_user = F_work[(F_work < n_user).all(axis=1)]
    return sequence_codec.SequenceEncoder(F_user, B.tocsr(), sphere_to_square(S[:n_user]), size)


def check_frames(frames, n):
    """``frames`` as (T, n, 3) float64, or ValueError naming what is wrong."""
    frames = np.asarray(frames, dtype=np.float64)
    if frames.ndim != 3 or frames.shape[1:] != (n, 3):
        raise ValueError(f"every layer must have the mesh's {n} vertices, got an array of shape {frames.shape}")
    if len(frames) < 1:
        raise ValueError("the sequence has no layers")
    if not np.isfinite(frames).all():
        bad = int((~np.isfinite(frames)).any(axis=(1, 2)).argmax())
        raise ValueError(f"layer {bad} has non-finite vertex coordinates")
    return frames


@one_blas_thread
def compress_sequence(encoder, frames, psnr=None, bpvf=None, step=None, progress=None,
                      handle_fractions=rate_control.HANDLE_FRACTIONS, **options):
    """Encode ``frames`` (T, n, 3) for a target ``psnr`` or ``bpvf`` (rate control also picks the
    handle share of ``handle_fractions``: :func:`rate_control.encode_for_target`), or with a
    fixed vertex ``step`` and the first share.

    Returns
    -------
    encoded : sequence_codec.EncodedSequence
    report : dict   totals (bytes, of which mesh_bytes and handle_bytes for the MESH and HNDL
                    chunks; the handles listed in HNDL; the step schedule; bpvf, psnr, kg_error),
                    why the given models were not used (``model_coding_skipped``, or None) and
                    one entry per layer
    """
    frames = check_frames(frames, encoder.R.shape[0])
    options["progress"] = progress
    # model coding only saves bytes: past what a decoder may be asked to run, code geometry instead
    skipped = model_layers.budget_problem(frames.shape[1], (options.get("models") or {}).values())
    if skipped:
        options["models"] = {}
    if step is not None:  # no target to compare handle shares at: the first one
        encoded = encoder.encode(frames, step, handle_fraction=handle_fractions[0], **options)
    else:
        encoded = rate_control.encode_for_target(encoder, frames, psnr=psnr, bpvf=bpvf,
                                                 handle_fractions=handle_fractions, **options)
    T, n = frames.shape[:2]
    errors = sequence_errors(frames, encoded.decoded)
    mesh_bytes = encoded.mesh_bytes
    layers = [{"layer": info.index, "intra": info.intra, "image_layer": bool(info.image_ratio), "bytes": info.bytes,
               "bpv": 8.0 * info.bytes / n, "psnr": layer_psnr, "model_coded": info.model,
               "handle_predicted": info.handle_predicted, "handle_interpolated": info.interpolated}
              for info, layer_psnr in zip(encoded.layers, errors["psnr_per_layer"])]
    report = {"layers_count": T, "vertices": n, "size": encoder.size, "mode": encoded.header.mode,
              "key_interval": encoded.header.key_interval, "step": encoded.header.step,
              "bytes": len(encoded.data), "mesh_bytes": mesh_bytes, "handle_bytes": encoded.handle_bytes,
              "handles": encoded.handle_count, "step_schedule": list(encoded.schedule),
              "bpvf": bits_per_vertex_frame(len(encoded.data), n, T),
              "bpvf_without_mesh": bits_per_vertex_frame(len(encoded.data) - mesh_bytes, n, T),
              "psnr": errors["psnr"], "kg_error": errors["kg_error"], "max_error": errors["max_error"],
              "model_coding_skipped": skipped, "layers": layers}
    return encoded, report
