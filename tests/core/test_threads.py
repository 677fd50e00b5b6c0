import os
import subprocess

import numpy as np
import pytest

from addon.core.distortion_energy import SymmetricDirichlet
from addon.core.threads import CHUNK, chunks, in_background, thread_count, thread_map
from addon.core.trust_region import flip_times, tangent_bases
from tests import shapes
from headless.launch import python_command
from tests.conftest import REPO


def test_thread_map_keeps_the_order(monkeypatch):
    monkeypatch.setenv("OCTAWAVE_THREADS", "3")
    assert thread_map(lambda k: k * k, range(50)) == [k * k for k in range(50)]
    assert chunks(10, 4) == [slice(0, 4), slice(4, 8), slice(8, 12)]


@pytest.mark.parametrize("value", ["0", "-2", "many", "1.5"])
def test_a_bad_thread_count_is_refused_by_name(monkeypatch, value):
    monkeypatch.setenv("OCTAWAVE_THREADS", value)
    with pytest.raises(ValueError, match="OCTAWAVE_THREADS must be a positive integer"):
        thread_count()


def test_threads_give_bit_identical_energy_derivatives_and_flip_times(monkeypatch):
    V, F = shapes.icosphere(5)  # 20,480 triangles: three chunks
    assert len(F) > 2 * CHUNK
    rng = np.random.default_rng(4)
    S = V + rng.normal(scale=2e-3, size=V.shape)
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    D = rng.normal(scale=3e-2, size=V.shape)
    energy = SymmetricDirichlet(V * [1.0, 1.5, 0.7], F, area_weight=8.0)
    T = np.stack(tangent_bases(S), axis=2)
    results = []
    for threads in ("1", "2", "3"):
        monkeypatch.setenv("OCTAWAVE_THREADS", threads)
        value, gradient, hessians = energy.derivatives(S, T)
        results.append((value, gradient.copy(), hessians.copy(), energy.value(S), flip_times(S, D, F)))
    assert np.isfinite(results[0][4]).any()  # the random step flips something: the roots are compared too
    for other in results[1:]:
        assert other[0] == results[0][0] and other[3] == results[0][3]
        assert all(np.array_equal(other[k], results[0][k]) for k in (1, 2, 4))


def test_in_background_runs_on_a_worker_and_hands_back_the_value_or_the_error(monkeypatch):
    import threading

    monkeypatch.setenv("OCTAWAVE_THREADS", "2")
    assert in_background(threading.current_thread).result() is not threading.current_thread()
    with pytest.raises(ZeroDivisionError):
        in_background(lambda: 1 / 0).result()


def test_with_one_thread_in_background_calls_only_when_the_result_is_asked_for(monkeypatch):
    monkeypatch.setenv("OCTAWAVE_THREADS", "1")
    calls = []
    pending = in_background(lambda x: calls.append(x) or 2 * x, 21)
    assert calls == []
    assert pending.result() == 42 and pending.result() == 42 and calls == [21]
    failing = in_background(lambda: 1 / 0)
    for _ in range(2):  # the error again, from the one call
        with pytest.raises(ZeroDivisionError):
            failing.result()


BLAS_SCRIPT = """
import hashlib, sys
import numpy as np
sys.path.insert(0, {repo!r})
from addon.core.parameterize import parameterize
from addon.core.layer_predictor import _least_squares
from addon.core.sequence import sequence_encoder
from addon.core.sequence_codec import decode_sequence
from tests.meshdata import load
V, F = load({mesh!r})
S, _ = parameterize(V, F)
rng = np.random.default_rng(0)
fits = [_least_squares(np.asfortranarray(rng.random((5261, p))), rng.random(5261)) for p in range(4, 20)]
frames = np.stack([V * (1 + 0.1 * k * V[:, 1:2] / np.ptp(V[:, 1])) for k in range(3)])
encoded = sequence_encoder(V, F, S, len(V), size=65).encode(frames, 1e-3 * np.ptp(V), handle_fraction=0.08)
print("digest", hashlib.sha1(S.tobytes() + b"".join(fit.tobytes() for fit in fits) + encoded.data).hexdigest())
print("decoded", hashlib.sha1(encoded.decoded.tobytes() + decode_sequence(encoded.data).frames.tobytes()).hexdigest())
"""


def test_results_do_not_depend_on_how_many_threads_blas_has(data, tmp_path):
    """OpenBLAS splits long dot products and some long matrix-vector reductions over its threads,
    and its LU rounds by thread count; the parameterization's and the sequence predictor's sums
    avoid the first, and the entry points run it on one thread (``threads.one_blas_thread``), so
    the map, the streams and the decoded layers are the same bits on a machine with another
    number of cores (before: the 5k-vertex head's map differed between one BLAS thread and two,
    and then the interpolated handles' decoded layers)."""
    script = tmp_path / "digest.py"
    script.write_text(BLAS_SCRIPT.format(repo=REPO, mesh=data("meshes", "decimated-max.obj")))
    digests = set()
    for threads in ("1", "2"):
        out = subprocess.run(python_command(str(script)), capture_output=True, text=True, check=True, timeout=120,
                             env={**os.environ, "OPENBLAS_NUM_THREADS": threads, "OCTAWAVE_THREADS": threads}).stdout
        digests |= {line for line in out.splitlines() if line.startswith(("digest ", "decoded "))}  # not a banner
    assert len(digests) == 2, digests
