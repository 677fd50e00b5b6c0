"""Plain-text mesh files that Blender has no importer for (OFF) and exact OBJ output."""

import io
import os

import numpy as np

from .atomic_file import write_atomically


class MeshFileError(ValueError):
    """A mesh file that cannot be read; the message names the file and the problem."""


def _data_lines(text):
    lines = (line.split("#", 1)[0].strip() for line in text.splitlines())
    return [line for line in lines if line]


def read_off(path):
    """Read an ASCII OFF file.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
        Polygons with more than three corners are fanned from their first corner; optional
        per-face colours after the corner indices are ignored.
    """
    name = os.path.basename(path)
    with open(path, "r", encoding="utf-8", errors="replace") as handle:
        lines = _data_lines(handle.read())
    if not lines or not lines[0].split()[0].endswith("OFF"):
        raise MeshFileError(f"{name}: not an OFF file (no 'OFF' header)")
    header = lines[0].split()
    if header[0] != "OFF":
        raise MeshFileError(f"{name}: only plain ASCII 'OFF' is supported, not '{header[0]}'")
    counts_line, body = (header[1:], lines[1:]) if len(header) > 1 else (lines[1].split() if len(lines) > 1 else [], lines[2:])
    try:
        n, m = int(counts_line[0]), int(counts_line[1])
    except (IndexError, ValueError):
        raise MeshFileError(f"{name}: bad counts line") from None
    if n < 0 or m < 0 or n + m > len(body):
        raise MeshFileError(f"{name}: header claims {n} vertices and {m} faces, file has {len(body)} data lines")
    try:
        V = np.array([line.split()[:3] for line in body[:n]], dtype=np.float64).reshape(n, 3)
        rows = [line.split() for line in body[n:n + m]]
        if all(len(r) == 4 and r[0] == "3" for r in rows):
            F = np.array(rows, dtype=np.int64)[:, 1:].reshape(-1, 3)
        else:
            F = np.array([tri for r in rows for tri in _fan(r)], dtype=np.int64).reshape(-1, 3)
    except ValueError as error:
        raise MeshFileError(f"{name}: bad vertex or face line ({error})") from None
    if len(F) and (F.min() < 0 or F.max() >= n):
        raise MeshFileError(f"{name}: face index out of range 0..{n - 1}")
    return V, F


def _fan(tokens):
    k = int(tokens[0])
    if k < 3 or len(tokens) < k + 1:
        raise ValueError(f"a face has {k} corners but {len(tokens) - 1} indices")
    c = [int(t) for t in tokens[1:k + 1]]
    return [(c[0], c[i], c[i + 1]) for i in range(1, k - 1)]


def write_obj(path, V, F, header=None):
    """Write positions and triangles as OBJ, one ``v`` line per vertex in the given order.

    Coordinates are written with 9 significant digits, which round-trips float32 exactly.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    text = io.StringIO(newline="\n")
    if header:
        text.write(f"# {header}\n")
    np.savetxt(text, V, fmt="v %.9g %.9g %.9g")
    np.savetxt(text, F + 1, fmt="f %d %d %d")
    write_atomically(path, text.getvalue().encode("utf-8"))
