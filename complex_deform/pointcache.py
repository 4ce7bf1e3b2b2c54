"""Point cache files that Blender's Mesh Cache modifier (and other software) reads: PC2 and MDD.

Pure Python and NumPy, no ``bpy``.  Both formats hold ``frames x points x 3``
float32 positions in the mesh's own (object-local) coordinates:

- PC2 (little-endian): ``b"POINTCACHE2\\0"``, int32 version (1), int32
  points, float32 start frame, float32 sample rate (frames per sample),
  int32 samples, then the float32 ``x y z`` of every point, sample by sample.
- MDD (big-endian): int32 frames, int32 points, one float32 time (seconds)
  per frame, then the float32 ``x y z`` of every point, frame by frame.

Writers stream frame by frame to a temporary file beside the target and
rename it into place when the last frame is in, so a failed or cancelled
bake never leaves a truncated cache where a good one was.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import numpy as np

FORMATS = ("PC2", "MDD")
PC2_MAGIC = b"POINTCACHE2\0"
PC2_HEADER = struct.Struct("<12siiffi")
MDD_HEADER = struct.Struct(">ii")
_DTYPE = {"PC2": np.dtype("<f4"), "MDD": np.dtype(">f4")}


@dataclass
class PointCache:
    """What a cache file holds: ``samples`` ``(frames, points, 3)`` float32 and its timing."""

    format: str
    samples: np.ndarray
    start_frame: float = 0.0  # PC2
    sample_rate: float = 1.0  # PC2
    times: np.ndarray | None = None  # MDD, seconds per frame


class CacheWriter:
    """Write a PC2 or MDD file one frame at a time: ``with CacheWriter(...) as w: w.write(xyz)``.

    ``times`` (MDD) defaults to ``frame / fps`` for frames counted from
    ``start_frame``.  Fewer frames than announced is an error (the header
    would lie), and the target is left untouched.
    """

    def __init__(self, path, format: str, n_points: int, n_frames: int, *,
                 start_frame: float = 0.0, sample_rate: float = 1.0, fps: float = 24.0, times=None):
        if format not in FORMATS:
            raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
        if n_points < 1 or n_frames < 1:
            raise ValueError(f"a point cache needs at least one point and one frame, got {n_points} x {n_frames}")
        self.path, self.format = os.fspath(path), format
        self.n_points, self.n_frames, self.written = n_points, n_frames, 0
        if format == "PC2":
            self._header = PC2_HEADER.pack(PC2_MAGIC, 1, n_points, start_frame, sample_rate, n_frames)
        else:
            if times is None:
                times = (start_frame + np.arange(n_frames)) / fps
            times = np.asarray(times, dtype=">f4")
            if times.shape != (n_frames,):
                raise ValueError(f"times: expected {n_frames} values, got {times.shape}")
            self._header = MDD_HEADER.pack(n_frames, n_points) + times.tobytes()
        self._temporary = f"{self.path}.partial"
        self._file = None

    def __enter__(self):
        self._file = open(self._temporary, "wb")
        self._file.write(self._header)
        return self

    def write(self, xyz) -> None:
        values = np.asarray(xyz)
        if values.shape != (self.n_points, 3):
            raise ValueError(f"frame {self.written}: expected ({self.n_points}, 3) positions, got {values.shape}")
        if self.written >= self.n_frames:
            raise ValueError(f"the cache was announced with {self.n_frames} frames; no more fit")
        self._file.write(np.ascontiguousarray(values, _DTYPE[self.format]).tobytes())
        self.written += 1

    def __exit__(self, kind, _value, _traceback):
        self._file.close()
        if kind is None and self.written != self.n_frames:
            os.remove(self._temporary)
            raise ValueError(f"only {self.written} of {self.n_frames} announced frames were written")
        if kind is None:
            os.replace(self._temporary, self.path)
        else:
            os.remove(self._temporary)
        return False


def write(path, format: str, samples, **timing) -> int:
    """Write all of ``samples`` ``(frames, points, 3)`` at once; returns the file size in bytes."""
    samples = np.asarray(samples)
    if samples.ndim != 3 or samples.shape[2] != 3:
        raise ValueError(f"samples: expected (frames, points, 3), got {samples.shape}")
    with CacheWriter(path, format, samples.shape[1], samples.shape[0], **timing) as writer:
        for frame in samples:
            writer.write(frame)
    return os.path.getsize(path)


def read(path) -> PointCache:
    """Read a PC2 or MDD file (told apart by PC2's magic bytes)."""
    with open(path, "rb") as file:
        data = file.read()
    if data.startswith(PC2_MAGIC):
        if len(data) < PC2_HEADER.size:
            raise ValueError(f"{path}: too short for a PC2 header")
        _magic, _version, points, start, rate, count = PC2_HEADER.unpack_from(data)
        samples = _samples(data, PC2_HEADER.size, count, points, "PC2")
        return PointCache("PC2", samples, start_frame=start, sample_rate=rate)
    if len(data) < MDD_HEADER.size:
        raise ValueError(f"{path}: too short to be a PC2 or MDD file")
    count, points = MDD_HEADER.unpack_from(data)
    times = np.frombuffer(data, ">f4", count, MDD_HEADER.size).astype(np.float32)
    samples = _samples(data, MDD_HEADER.size + 4 * count, count, points, "MDD")
    return PointCache("MDD", samples, times=times)


def _samples(data: bytes, offset: int, frames: int, points: int, format: str) -> np.ndarray:
    expected = offset + frames * points * 12
    if frames < 0 or points < 0 or len(data) != expected:
        raise ValueError(f"{format} file of {len(data)} bytes does not match its header "
                         f"({frames} frames x {points} points: {expected} bytes)")
    flat = np.frombuffer(data, _DTYPE[format], frames * points * 3, offset)
    return flat.astype(np.float32).reshape(frames, points, 3)
