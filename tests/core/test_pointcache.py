"""PC2 and MDD files against byte layouts written by hand here (struct, not the module's code).

That Blender's Mesh Cache modifier reads them back is checked in
``tests/blender/test_blender_bake.py``.
"""

import struct

import numpy as np
import pytest

from complex_deform import pointcache


def _samples(frames=3, points=5, seed=0):
    return np.random.default_rng(seed).normal(size=(frames, points, 3)).astype(np.float32)


def test_pc2_bytes_match_the_published_layout(tmp_path):
    samples = _samples()
    path = tmp_path / "a.pc2"
    size = pointcache.write(path, "PC2", samples, start_frame=7.0, sample_rate=1.0)
    expected = b"POINTCACHE2\x00" + struct.pack("<i", 1) + struct.pack("<i", 5) + struct.pack("<f", 7.0)
    expected += struct.pack("<f", 1.0) + struct.pack("<i", 3)
    expected += b"".join(struct.pack("<3f", *p) for frame in samples for p in frame)
    assert path.read_bytes() == expected
    assert size == len(expected) == 32 + 3 * 5 * 12


def test_mdd_bytes_match_the_published_layout(tmp_path):
    samples = _samples(frames=4, points=2)
    path = tmp_path / "a.mdd"
    pointcache.write(path, "MDD", samples, start_frame=10, fps=25.0)
    expected = struct.pack(">ii", 4, 2) + struct.pack(">4f", *[(10 + k) / 25.0 for k in range(4)])
    expected += b"".join(struct.pack(">3f", *p) for frame in samples for p in frame)
    assert path.read_bytes() == expected


@pytest.mark.parametrize("format", pointcache.FORMATS)
def test_read_returns_what_was_written(tmp_path, format):
    samples = _samples(frames=6, points=11, seed=1)
    path = tmp_path / f"a.{format.lower()}"
    pointcache.write(path, format, samples, start_frame=3.0, times=np.arange(6) * 0.5 if format == "MDD" else None)
    cache = pointcache.read(path)
    assert cache.format == format
    np.testing.assert_array_equal(cache.samples, samples)
    if format == "PC2":
        assert (cache.start_frame, cache.sample_rate) == (3.0, 1.0)
    else:
        np.testing.assert_array_equal(cache.times, np.arange(6) * 0.5)


def test_hand_made_file_is_read(tmp_path):
    path = tmp_path / "hand.pc2"
    path.write_bytes(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, 1, 0.0, 1.0, 2)
                     + struct.pack("<6f", 1, 2, 3, 4, 5, 6))
    np.testing.assert_array_equal(pointcache.read(path).samples, [[[1, 2, 3]], [[4, 5, 6]]])


def test_truncated_file_is_refused(tmp_path):
    path = tmp_path / "short.mdd"
    path.write_bytes(struct.pack(">ii", 2, 3) + b"\0" * 8)
    with pytest.raises(ValueError, match="does not match its header"):
        pointcache.read(path)


def test_failed_stream_leaves_the_old_file(tmp_path):
    path = tmp_path / "keep.pc2"
    path.write_bytes(b"old")
    with pytest.raises(ValueError, match="only 1 of 2"):
        with pointcache.CacheWriter(path, "PC2", 2, 2) as writer:
            writer.write(np.zeros((2, 3)))
    with pytest.raises(RuntimeError):
        with pointcache.CacheWriter(path, "MDD", 2, 1) as writer:
            raise RuntimeError("cancelled")
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.pc2"]


def test_bad_shapes_are_refused(tmp_path):
    with pytest.raises(ValueError, match="format"):
        pointcache.CacheWriter(tmp_path / "x", "ABC", 1, 1)
    with pytest.raises(ValueError, match="at least one"):
        pointcache.CacheWriter(tmp_path / "x", "PC2", 0, 1)
    with pytest.raises(ValueError, match=r"\(3, 3\)"):
        with pointcache.CacheWriter(tmp_path / "x", "PC2", 3, 1) as writer:
            writer.write(np.zeros((2, 3)))


def test_a_truncated_pc2_header_is_a_clear_error(tmp_path):
    path = tmp_path / "short.pc2"
    path.write_bytes(b"POINTCACHE2\0" + b"\x01\x00")
    with pytest.raises(ValueError, match="too short for a PC2 header"):
        pointcache.read(path)
