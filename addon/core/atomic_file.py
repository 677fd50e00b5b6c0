"""Write a file so that readers see the old file or the new one, never half of either."""

import os


def write_atomically(path, data):
    """Write ``data`` (bytes) to a hidden temporary file beside ``path``, then rename it over
    ``path``. An error or interruption before the rename leaves ``path`` as it was and removes
    the temporary file."""
    directory = os.path.dirname(os.path.abspath(path))
    temporary = os.path.join(directory, f".{os.path.basename(path)}.{os.getpid()}.tmp")
    try:
        with open(temporary, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)
