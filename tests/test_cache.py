"""The disk cache: reuse, atomic writes, checksums, rebuild of corrupt files, keys."""

import os

import numpy as np
import pytest

from natural_control.images import load_source
from natural_control.infra.cache import Cache, CorruptCacheWarning
from natural_control.representations import design_matrix


def _builder(calls, value=1.5):
    def build(out):
        calls.append(1)
        out[...] = value + np.arange(out.size).reshape(out.shape)

    return build


def test_second_get_reads_the_file(tmp_path):
    cache, calls = Cache(tmp_path), []
    a = cache.get_or_build({"x": 1}, (4, 5), np.float32, _builder(calls))
    b = cache.get_or_build({"x": 1}, (4, 5), np.float32, _builder(calls))
    assert calls == [1] and isinstance(b, np.memmap) and b.dtype == np.float32
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(np.load(next(tmp_path.glob("*.npy"))), 1.5 + np.arange(20).reshape(4, 5))


@pytest.mark.parametrize("damage", ["flip", "truncate"])
def test_corrupt_file_is_reported_and_rebuilt(tmp_path, damage):
    cache, calls = Cache(tmp_path), []
    cache.get_or_build({"x": 2}, (50, 50), np.float64, _builder(calls))
    (path,) = tmp_path.glob("*.npy")
    data = bytearray(path.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0xFF
    else:
        data = data[: len(data) - 100]
    path.write_bytes(bytes(data))
    with pytest.warns(CorruptCacheWarning, match="corrupt"):
        again = cache.get_or_build({"x": 2}, (50, 50), np.float64, _builder(calls))
    assert calls == [1, 1]
    np.testing.assert_array_equal(again, 1.5 + np.arange(2500).reshape(50, 50))


def test_crash_during_build_leaves_nothing_behind(tmp_path):
    cache = Cache(tmp_path)

    def crash(out):
        out[:2] = 7.0
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        cache.get_or_build({"x": 3}, (10, 10), np.float64, crash)
    assert list(tmp_path.iterdir()) == []
    assert cache.load(Cache.key({"x": 3, "shape": [10, 10], "dtype": "<f8"})) is None


def test_keys_separate_representation_seed_dtype_and_image(tmp_path, monkeypatch):
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path / "env"))
    assert Cache().root == tmp_path / "env"
    cache = Cache(tmp_path / "c")
    src = load_source("builtin:camera")
    runs = [
        ("sparse-x4", 0, np.float64),
        ("sparse-x4", 1, np.float64),
        ("sparse-x4", 0, np.float32),
        ("whitened", 0, np.float64),
    ]
    for name, seed, dtype in runs:
        cached = design_matrix(src, name, 100, seed=seed, dtype=dtype, cache=cache)
        np.testing.assert_array_equal(cached, design_matrix(src, name, 100, seed=seed, dtype=dtype, cache=None))
    assert len(list((tmp_path / "c").glob("*.npy"))) == 4
    design_matrix("builtin:coffee", "whitened", 100, cache=cache)
    assert len(list((tmp_path / "c").glob("*.npy"))) == 5
    design_matrix(src, "sparse-x4", 100, seed=1, cache=cache)  # reused
    assert len(list((tmp_path / "c").glob("*.npy"))) == 5
    assert not [p for p in (tmp_path / "c").iterdir() if p.suffix != ".npy"]
    assert all(os.path.getsize(p) > 0 for p in (tmp_path / "c").iterdir())


def test_entry_copied_under_another_key_is_rebuilt(tmp_path):
    cache, calls = Cache(tmp_path), []
    cache.get_or_build({"x": 5}, (4, 4), np.float64, _builder(calls, 1.0))
    cache.get_or_build({"x": 6}, (4, 4), np.float64, _builder(calls, 2.0))
    five, six = (cache.path(Cache.key({"x": x, "shape": [4, 4], "dtype": "<f8"})) for x in (5, 6))
    six.write_bytes(five.read_bytes())  # a valid entry, but of another key
    with pytest.warns(CorruptCacheWarning, match="not the entry of its key"):
        again = cache.get_or_build({"x": 6}, (4, 4), np.float64, _builder(calls, 2.0))
    assert calls == [1, 1, 1]
    np.testing.assert_array_equal(again, 2.0 + np.arange(16).reshape(4, 4))


def test_entry_that_is_a_folder_is_left_alone_and_computed_without_the_cache(tmp_path):
    cache, calls = Cache(tmp_path), []
    cache.get_or_build({"x": 7}, (3, 3), np.float64, _builder(calls))
    (path,) = tmp_path.glob("*.npy")
    path.unlink()
    path.mkdir()
    with pytest.warns(CorruptCacheWarning, match="is a folder, not a regular file"):
        again = cache.get_or_build({"x": 7}, (3, 3), np.float64, _builder(calls))
    assert calls == [1, 1] and path.is_dir() and list(tmp_path.iterdir()) == [path]
    np.testing.assert_array_equal(again, 1.5 + np.arange(9).reshape(3, 3))


def test_the_command_line_gives_a_bad_cache_entry_one_warning_line(tmp_path, capsys):
    from natural_control.cli import main

    args = ["represent", "--images", "builtin:camera", "--representation", "whitened", "--states", "27"]
    cache = ["--cache-dir", str(tmp_path / "cache")]
    assert main([*args, *cache, "--out", str(tmp_path / "a.npy")]) == 0
    (entry,) = (tmp_path / "cache").glob("*.npy")
    entry.unlink()
    entry.mkdir()
    capsys.readouterr()
    assert main([*args, *cache, "--out", str(tmp_path / "b.npy")]) == 0
    err = capsys.readouterr().err
    assert (
        err
        == f"natural-control: warning: cache entry {entry} is a folder, not a regular file; computing without the cache (remove it to cache this array again).\n"
    )
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))


def test_the_lasso_code_is_keyed_by_the_version_of_spams_it_computes_with(tmp_path, monkeypatch):
    from natural_control.representations import identity

    cache = Cache(tmp_path)
    first = design_matrix("dead-leaves:240", "lasso-x4", 27, cache=cache)
    installed = identity.distribution_of("spams")
    assert installed is not None and installed[0] == "spams-bin"
    monkeypatch.setattr(identity, "distribution_of", lambda top: (installed[0], "0.0") if top == "spams" else None)
    np.testing.assert_array_equal(design_matrix("dead-leaves:240", "lasso-x4", 27, cache=cache), first)
    assert len(list(tmp_path.glob("*.npy"))) == 2
