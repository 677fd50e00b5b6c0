"""A disk cache of sphere maps: parameterizing the same surface with the same settings again
(another copy of a mesh, a batch re-run, a reverted edit) reads the map instead of optimizing.

Entries are keyed by a hash of the working surface (vertices, faces), the settings and the
source of the parameterization code itself, so any change to the algorithm misses. Files are
treated as untrusted: a cached map must have the right shape, be finite and lie on the unit
sphere, or it is ignored (and replaced by the next store).
"""

import ast
import hashlib
import io
import json
import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from .atomic_file import write_atomically

MAX_BYTES = 512 * 2 ** 20  # the oldest entries go once the folder holds more than this


def parameterization_sources(root="parameterize.py"):
    """Names of the core modules a sphere map depends on: ``root`` and, transitively, every
    module it imports from this package — sorted, so the digest does not depend on walk order."""
    here = Path(__file__).parent
    found, pending = set(), [root]
    while pending:
        name = pending.pop()
        if name in found:
            continue
        found.add(name)
        for node in ast.walk(ast.parse((here / name).read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                modules = [node.module] if node.module else [alias.name for alias in node.names]
                pending.extend(module.split(".")[0] + ".py" for module in modules)
    return sorted(found)


def _code_digest():
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for name in parameterization_sources():
        digest.update((here / name).read_bytes())
    return digest.hexdigest()


CODE_DIGEST = _code_digest()


def cache_key(V, F, **settings):
    """Hex key of a parameterization of ``V`` (n, 3), ``F`` (m, 3) with ``settings``."""
    digest = hashlib.sha256(CODE_DIGEST.encode())
    digest.update(np.ascontiguousarray(V, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(F, dtype="<i8").tobytes())
    digest.update(json.dumps(settings, sort_keys=True).encode())
    return digest.hexdigest()


class SphereCache:
    """Sphere maps in ``directory`` (created when first stored to), one ``.npz`` per key."""

    def __init__(self, directory, max_bytes=MAX_BYTES):
        self.directory = Path(directory)
        self.max_bytes = max_bytes

    def _path(self, key):
        return self.directory / f"sphere-{key}.npz"

    def load(self, key, n):
        """``(S (n, 3), report dict)`` stored under ``key``, or None (missing or unusable)."""
        path = self._path(key)
        limit = 24 * n + 2 ** 20  # what a map of n vertices and its report can take
        try:
            with zipfile.ZipFile(path) as archive:
                members = {info.filename: info for info in archive.infolist()}
                if set(members) != {"sphere.npy", "report.npy"} or any(i.file_size > limit for i in members.values()):
                    return None
                S = np.load(io.BytesIO(archive.read("sphere.npy")), allow_pickle=False)
                report = json.loads(np.load(io.BytesIO(archive.read("report.npy")), allow_pickle=False).tobytes())
        except Exception:  # noqa: BLE001 - whatever is wrong with a cache file, it is a miss
            return None
        if (S.shape != (n, 3) or S.dtype != np.float64 or not np.isfinite(S).all()
                or np.abs(np.linalg.norm(S, axis=1) - 1.0).max() > 1e-9 or not isinstance(report, dict)):
            return None
        try:
            os.utime(path)  # recently used: pruned last
        except OSError:  # another Blender pruned it meanwhile: the map read is still good
            pass
        return S, report

    def store(self, key, S, report):
        """Save a map (atomically), then prune the oldest entries beyond ``max_bytes``."""
        self.directory.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        np.savez(buffer, sphere=np.asarray(S, dtype=np.float64),
                 report=np.frombuffer(json.dumps(report).encode(), dtype=np.uint8))
        write_atomically(self._path(key), buffer.getvalue())
        self.prune()

    def _listing(self):
        """``(path, bytes)`` of the cached files, oldest use first. Another Blender sharing the
        folder may remove files at any moment: a file gone before it is measured is left out."""
        try:
            paths = list(self.directory.glob("sphere-*.npz"))
        except OSError:
            return []
        listed = []
        for path in paths:
            try:
                status = path.stat()
            except OSError:
                continue
            if stat.S_ISREG(status.st_mode):
                listed.append((status.st_mtime, status.st_size, path))
        return [(path, size) for _, size, path in sorted(listed)]

    def entries(self):
        """The cached files, oldest use first."""
        return [path for path, _ in self._listing()]

    def size(self):
        return sum(size for _, size in self._listing())

    def prune(self):
        listing = self._listing()
        total = sum(size for _, size in listing)
        for path, size in listing:
            if total <= self.max_bytes:
                break
            total -= size
            path.unlink(missing_ok=True)

    def clear(self):
        """Remove every cached map; returns how many."""
        files = self.entries()
        for path in files:
            path.unlink(missing_ok=True)
        return len(files)
