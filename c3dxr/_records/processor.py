"""Processor formats: the only place that knows byte order and DEC (VAX F) floats.

A C3D file declares one of three processor types in byte 3 of its parameter section.  Every
16-bit integer and 32-bit float of the file (header words, parameter offsets and values, data)
follows it.  :class:`Processor` bundles what depends on it: the numpy dtypes of the stored
words and a float codec.  For Intel and MIPS the codec is a plain IEEE cast; for DEC it is the
exact VAX F_floating conversion in both directions (docs/format.md §4.1).

Record layer; imports numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_FRACTION_BITS = 23
_VAX_BIAS = 129  # value = (1 + f / 2**23) * 2**(e - 129)
VAX_MAX = float(np.ldexp(2.0 - 2.0**-23, 126))  # the largest VAX F float, exponent 255 (just under 2**127)


def vax_to_float(raw: np.ndarray) -> np.ndarray:
    """Decode VAX F floats held as little-endian uint32 words into float64, exactly.

    The four stored bytes ``b0 b1 b2 b3`` form two little-endian 16-bit words; the first holds
    the sign, the 8-bit exponent and the top 7 fraction bits, the second the low 16 bits.  An
    exponent of 0 is zero when the sign is clear and a reserved operand (returned as NaN) when
    it is set.  Every other pattern is a normal number that float64 holds exactly.
    """
    raw = np.asarray(raw, dtype=np.uint32)
    high = raw & 0xFFFF  # first stored word
    low = raw >> 16
    sign = high >> 15
    exponent = ((high >> 7) & 0xFF).astype(np.int64)
    fraction = ((high & 0x7F) << 16) | low
    mantissa = 1.0 + fraction.astype(np.float64) / (1 << _FRACTION_BITS)
    value = np.ldexp(mantissa, exponent - _VAX_BIAS)
    value = np.where(sign == 1, -value, value)
    zero = exponent == 0
    return np.where(zero, np.where(sign == 1, np.nan, 0.0), value)


def float_to_vax(values: np.ndarray) -> np.ndarray:
    """Encode floats as VAX F floats held as little-endian uint32 words, rounding to nearest.

    Zero and magnitudes below 2**-128 become the VAX zero (the format has no infinity and no
    denormals), NaN the reserved operand (sign set, exponent 0), which :func:`vax_to_float`
    reads as NaN; magnitudes beyond the VAX range clamp to its largest value, VAX_MAX.
    """
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    magnitude = np.where(finite, np.abs(v), 0.0)
    m, ex = np.frexp(magnitude)  # magnitude = m * 2**ex, 0.5 <= m < 1
    fraction = np.rint((2.0 * m - 1.0) * (1 << _FRACTION_BITS)).astype(np.int64)
    exponent = ex.astype(np.int64) + 128
    carry = fraction == (1 << _FRACTION_BITS)
    fraction = np.where(carry, 0, fraction)
    exponent = np.where(carry, exponent + 1, exponent)
    overflow = (exponent > 255) | np.isinf(v)
    exponent = np.where(overflow, 255, exponent)
    fraction = np.where(overflow, (1 << _FRACTION_BITS) - 1, fraction)
    zero = (finite & (magnitude == 0.0)) | (exponent <= 0) | np.isnan(v)  # infinities clamp above
    sign = (v < 0).astype(np.int64)
    high = (sign << 15) | (exponent << 7) | (fraction >> 16)
    low = fraction & 0xFFFF
    words = ((low << 16) | high).astype(np.uint32)
    words = np.where(zero, np.uint32(0), words)
    return np.where(np.isnan(v), np.uint32(0x8000), words).astype(np.uint32)


@dataclass(frozen=True)
class Processor:
    """Everything of a file that depends on its processor type."""

    code: int  # 84, 85 or 86 as stored in the parameter section
    name: str  # "intel", "dec" or "mips"
    byteorder: str  # "<" or ">"

    @property
    def int16(self) -> np.dtype:
        return np.dtype(self.byteorder + "i2")

    @property
    def uint16(self) -> np.dtype:
        return np.dtype(self.byteorder + "u2")

    @property
    def float_word(self) -> np.dtype:
        """dtype of a stored 32-bit float word (raw uint32 bits for DEC)."""
        return np.dtype("<u4") if self.name == "dec" else np.dtype(self.byteorder + "f4")

    def decode_float(self, raw: np.ndarray) -> np.ndarray:
        """Stored float words to float32 values (DEC converted exactly, then rounded to float32)."""
        if self.name == "dec":
            return vax_to_float(raw).astype(np.float32)
        return np.asarray(raw).astype(np.float32)

    def decode_float64(self, raw: np.ndarray) -> np.ndarray:
        """Stored float words to float64 values, exactly for every processor type."""
        if self.name == "dec":
            return vax_to_float(raw)
        return np.asarray(raw).astype(np.float64)

    def encode_float(self, values: np.ndarray) -> np.ndarray:
        """Float values to stored float words (an array of :attr:`float_word`)."""
        if self.name == "dec":
            return float_to_vax(values)
        return np.asarray(values, dtype=np.float64).astype(self.float_word)


INTEL = Processor(84, "intel", "<")
DEC = Processor(85, "dec", "<")
MIPS = Processor(86, "mips", ">")

PROCESSORS: dict[str, Processor] = {p.name: p for p in (INTEL, DEC, MIPS)}
BY_CODE: dict[int, Processor] = {p.code: p for p in (INTEL, DEC, MIPS)}
