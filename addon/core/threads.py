"""Chunked work spread over the machine's cores, for numpy kernels that release the GIL.

Each chunk writes its own slice of preallocated arrays and results come back in chunk
order, so every figure is bit-identical whatever the number of threads.
"""

import os
from concurrent.futures import ThreadPoolExecutor

MAX_THREADS = 4  # numpy's per-call overhead holds the GIL; more threads than this stop paying
CHUNK = 8192  # rows per task: each numpy call runs long enough to hide its overhead, and the
# chunk's temporaries stay cache-sized

_pools = {}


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
