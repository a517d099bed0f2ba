"""Record layer: the ROTATION data section (C-Motion's 4x4 segment transforms, docs/format.md §7.7).

Decoding (:class:`RotationDescription`) and encoding (:func:`encode_rotations`) of its float words.
Imports: numpy and the processor record only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .processor import Processor


@dataclass
class RotationDescription:
    """The ROTATION data section (C-Motion, docs/format.md §7.7): per frame, ``subsamples`` x ``segments``
    records of 17 floats, a 4x4 local-to-lab transform stored column-major and a reliability."""

    processor: Processor
    offset: int  # file byte offset of the section
    frame_count: int
    subsamples: int
    segments: int

    @property
    def dtype(self) -> np.dtype:
        return np.dtype((self.processor.float_word, (self.subsamples, self.segments, 17)))

    @property
    def byte_count(self) -> int:
        """Bytes of the section's frames (from ``offset``)."""
        return self.frame_count * self.dtype.itemsize

    def decode(self, section: bytes | memoryview) -> tuple[np.ndarray, np.ndarray]:
        """(transforms (frame, subsample, segment, row, column), reliability (frame, subsample, segment))
        from the ``byte_count`` bytes of the section."""
        raw = np.frombuffer(section, dtype=self.dtype, count=self.frame_count)
        values = self.processor.decode_float(raw)
        shape = values.shape[:-1]
        matrices = values[..., :16].reshape(*shape, 4, 4).swapaxes(-1, -2)  # column-major in the file
        return np.ascontiguousarray(matrices), values[..., 16].copy()


def encode_rotations(matrices: np.ndarray, reliability: np.ndarray, processor: Processor) -> np.ndarray:
    """The stored float words of a ROTATION section: the inverse of RotationDescription.decode."""
    shape = matrices.shape[:-2]
    values = np.empty((*shape, 17), dtype=np.float64)
    values[..., :16] = np.asarray(matrices, np.float64).swapaxes(-1, -2).reshape(*shape, 16)
    values[..., 16] = reliability
    return processor.encode_float(values)
