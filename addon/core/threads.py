"""Chunked work spread over the machine's cores, for numpy kernels that release the GIL.

Each chunk writes its own slice of preallocated arrays and results come back in chunk
order, so every figure is bit-identical whatever the number of threads.
"""

import functools
import os
import threading
from concurrent.futures import ThreadPoolExecutor

MAX_THREADS = 4  # numpy's per-call overhead holds the GIL; more threads than this stop paying
CHUNK = 8192  # rows per task: each numpy call runs long enough to hide its overhead, and the
# chunk's temporaries stay cache-sized

_pools = {}
_background = []  # the one worker of :func:`in_background`, made on first use
_blas = {"lock": threading.Lock(), "depth": 0, "controller": None, "limiter": None}


def thread_count():
    """``OCTAWAVE_THREADS`` when set (a positive integer), else the usable cores, at most 4."""
    requested = os.environ.get("OCTAWAVE_THREADS", "").strip()
    if requested:
        if not requested.isdigit() or int(requested) < 1:
            raise ValueError(f"OCTAWAVE_THREADS must be a positive integer, not '{requested}'")
        return int(requested)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # macOS and Windows have no affinity call
        cores = os.cpu_count() or 1
    return max(1, min(MAX_THREADS, cores))


def chunks(count, size=CHUNK):
    """Slices covering ``range(count)`` in pieces of ``size``."""
    return [slice(start, start + size) for start in range(0, count, size)]


def thread_map(function, items):
    """``[function(item) for item in items]`` on :func:`thread_count` threads, in order.

    Worth it only when each call runs for milliseconds: shorter ones lose more to handing
    the GIL back and forth than they gain.
    """
    items = list(items)
    threads = min(thread_count(), len(items))
    if threads <= 1:
        return [function(item) for item in items]
    if threads not in _pools:
        _pools[threads] = ThreadPoolExecutor(threads, thread_name_prefix="octawave")
    return list(_pools[threads].map(function, items))


class _Deferred:
    """A call made on the first ``result()`` (then remembered, value or error): a
    :class:`concurrent.futures.Future` stand-in for a machine with one core to use."""

    def __init__(self, function, args):
        self._call, self._outcome = (function, args), None

    def result(self):
        if self._outcome is None:
            function, args = self._call
            try:
                self._outcome = (True, function(*args))
            except Exception as error:  # handed to whoever asks, as a Future would
                self._outcome = (False, error)
        done, value = self._outcome
        if not done:
            raise value
        return value


def in_background(function, *args):
    """``function(*args)`` started on a worker thread, for work that releases the GIL (SuperLU's
    factorization does), whose ``.result()`` returns its value or raises its error. With one
    thread to use (:func:`thread_count`) the call is only made when ``.result()`` asks for it,
    so work that turns out not to be needed costs nothing."""
    if thread_count() <= 1:
        return _Deferred(function, args)
    if not _background:
        _background.append(ThreadPoolExecutor(1, thread_name_prefix="octawave-background"))
    return _background[0].submit(function, *args)


def one_blas_thread(function):
    """``function`` run with OpenBLAS (numpy's and scipy's copies) on one thread, restored once
    the outermost such call returns.

    The OctaWave work is many small dense products and factorizations, and OpenBLAS's threads
    cost more than they give there (armadillo bend on 2 cores: encode 17-23 → 25 layers/s,
    decode 93-110 → 157 layers/s, half the CPU time); :func:`thread_map` spreads the work that
    pays instead. And LAPACK's LU and some products round differently on another number of
    threads, which made rate control's streams depend on the machine's cores."""

    @functools.wraps(function)
    def limited(*args, **kwargs):
        with _blas["lock"]:
            if _blas["depth"] == 0:
                _blas["limiter"] = _blas_controller().limit(limits=1, user_api="blas")
            _blas["depth"] += 1
        try:
            return function(*args, **kwargs)
        finally:
            with _blas["lock"]:
                _blas["depth"] -= 1
                if _blas["depth"] == 0:
                    _blas["limiter"].restore_original_limits()
                    _blas["limiter"] = None

    return limited


def _blas_controller():
    """threadpoolctl's view of the BLAS libraries, listed once both numpy and scipy are loaded."""
    if _blas["controller"] is None:
        import importlib

        from threadpoolctl import ThreadpoolController

        importlib.import_module("scipy.linalg")  # scipy's own OpenBLAS, loaded before the listing
        _blas["controller"] = ThreadpoolController()
    return _blas["controller"]
