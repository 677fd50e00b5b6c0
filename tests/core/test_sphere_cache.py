"""The sphere-map cache: round trip, keys, untrusted files, pruning."""

import numpy as np

from addon.core.sphere_cache import SphereCache, cache_key, parameterization_sources
from tests import shapes


def unit(n, seed=0):
    S = np.random.default_rng(seed).normal(size=(n, 3))
    return S / np.linalg.norm(S, axis=1, keepdims=True)


def test_round_trip_and_miss(tmp_path):
    cache = SphereCache(tmp_path / "new")
    S = unit(50)
    assert cache.load("k", 50) is None
    cache.store("k", S, {"flips": 0})
    loaded, report = cache.load("k", 50)
    np.testing.assert_array_equal(loaded, S)
    assert report == {"flips": 0}
    assert cache.load("k", 51) is None  # another vertex count


def test_keys_follow_surface_and_settings():
    V, F = shapes.icosphere(1)
    key = cache_key(V, F, method="trsp", iterations=100)
    assert key == cache_key(V.copy(), F.copy(), iterations=100, method="trsp")
    moved = V.copy()
    moved[0, 0] += 1e-12
    assert key != cache_key(moved, F, method="trsp", iterations=100)
    assert key != cache_key(V, F[:, ::-1], method="trsp", iterations=100)
    assert key != cache_key(V, F, method="trsp", iterations=99)


def test_the_code_digest_covers_every_module_a_map_depends_on():
    sources = parameterization_sources()
    # spherical_init solves its Tutte systems through sparse_spd and finds boundaries with topology
    assert {"parameterize.py", "spherical_init.py", "trust_region.py", "sparse_spd.py", "topology.py"} <= set(sources)
    assert "compress.py" not in sources and sources == sorted(sources)


def test_unusable_entries_are_misses(tmp_path):
    cache = SphereCache(tmp_path)
    cache.store("off-sphere", 2 * unit(10), {})
    cache.store("nan", np.full((10, 3), np.nan), {})
    cache.store("not-a-dict", unit(10), [1, 2])
    (tmp_path / "sphere-garbage.npz").write_bytes(b"\x00" * 100)
    for key in ("off-sphere", "nan", "not-a-dict", "garbage"):
        assert cache.load(key, 10) is None, key


def test_an_entry_claiming_a_huge_member_is_not_read(tmp_path):
    import zipfile

    with zipfile.ZipFile(tmp_path / "sphere-bomb.npz", "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("sphere.npy", b"\x00" * (50 * 2 ** 20))  # 50 MiB of zeros in a few KB
        archive.writestr("report.npy", b"")
    assert (tmp_path / "sphere-bomb.npz").stat().st_size < 2 ** 20
    assert SphereCache(tmp_path).load("bomb", 10) is None


def test_prune_keeps_the_most_recent_within_the_budget(tmp_path):
    import os

    cache = SphereCache(tmp_path, max_bytes=10 ** 9)
    for i in range(4):
        cache.store(f"e{i}", unit(1000, i), {})
        os.utime(cache._path(f"e{i}"), (1000 + i, 1000 + i))
    one = cache._path("e0").stat().st_size
    cache.load("e0", 1000)  # used now: the newest
    cache.max_bytes = 2 * one + 1
    cache.prune()
    assert sorted(p.name for p in cache.entries()) == ["sphere-e0.npz", "sphere-e3.npz"]
    assert cache.clear() == 2 and cache.entries() == []


def test_files_removed_by_another_blender_meanwhile_are_not_errors(tmp_path, monkeypatch):
    """Two Blenders share the temporary folder's cache: one may prune an entry between the
    other's listing and its measuring, or between reading a map and marking it used."""
    import os
    from pathlib import Path

    cache = SphereCache(tmp_path, max_bytes=10 ** 9)
    cache.store("kept", unit(100), {})
    gone = tmp_path / "sphere-gone.npz"
    listed, measured, looks = Path.glob, Path.stat, []

    def listing_with_gone(self, pattern):
        return [*listed(self, pattern), gone]

    def gone_after_one_look(self, *args, **kwargs):
        if self != gone:
            return measured(self, *args, **kwargs)
        looks.append(self)
        if len(looks) > 1:
            raise FileNotFoundError(self)
        return measured(cache._path("kept"))

    monkeypatch.setattr(Path, "glob", listing_with_gone)
    monkeypatch.setattr(Path, "stat", gone_after_one_look)
    cache.max_bytes = 1
    cache.prune()  # listed, then gone when measured or removed
    assert cache.entries() == [] and cache.size() == 0
    monkeypatch.undo()

    cache.max_bytes = 10 ** 9
    cache.store("read", unit(100), {"flips": 0})

    def pruned_meanwhile(path, *args):
        raise FileNotFoundError(path)

    monkeypatch.setattr(os, "utime", pruned_meanwhile)
    S, report = cache.load("read", 100)
    assert S.shape == (100, 3) and report == {"flips": 0}
