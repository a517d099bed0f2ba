"""Model: a float-storage rewrite gives back every untouched analog word bit for bit.

Decoding is ``float32(stored x factor)``; for a factor that is not a power of two, two
neighbouring stored floats often decode to the same float32 (x -> x * f loses a bit wherever the
product's mantissa carries into a new binade), so the decoded values cannot say which of the
two the file held.  The writer takes the source file's own word wherever it decodes to exactly
the value being written (c3dxr/_model/words.py).  The files here are generated from stored
words chosen at random, so the expected words are known without any decoder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import c3dxr
from c3dxr._model.words import SOURCE_ENCODING
from c3dxr._records.reader import C3DFile
from tests.support.corpus import corpus_params, corpus_path, corpus_rows, open_corpus
from tests.support.synthetic import c3d_bytes

CHANNELS = 48


def _stored_and_file(tmp_path: Path, processor: str = "intel") -> tuple[np.ndarray, Path]:
    """Random stored float32 words under 48 scales (a log-uniform spread, none a power of two)
    and GEN_SCALE 0.7.  c3d_bytes stores ``real / factor`` in float64: with ``real`` = stored x
    factor (exact in float64, a product of two float32) that is the stored word itself."""
    rng = np.random.default_rng(11)
    scales = (10.0 ** rng.uniform(-5, 2, CHANNELS)).astype(np.float32)
    factor = (scales.astype(np.float64) * 0.7).astype(np.float32)
    stored = (rng.standard_normal((400, 3, CHANNELS)) * 2000).astype(np.float32)
    real = stored.astype(np.float64) * factor.astype(np.float64)
    data = c3d_bytes(
        np.zeros((400, 2, 3)), analogs=real, analog_scale=scales, gen_scale=0.7, storage="float", processor=processor
    )
    path = tmp_path / f"source-{processor}.c3d"
    path.write_bytes(data)
    with C3DFile.open(path) as c3d:  # the premise: the file holds exactly these words
        np.testing.assert_array_equal(
            c3d.data.layout.processor.decode_float(c3d.raw_frames()["analogs"])
            if processor == "dec"
            else c3d.raw_frames()["analogs"],
            stored,
        )
    return stored, path


def _words(path: Path) -> np.ndarray:
    with C3DFile.open(path, errors="ignore") as c3d:
        return np.array(c3d.raw_frames()["analogs"])


@pytest.mark.parametrize(
    ("processor", "how"),
    [("intel", "lazy"), ("intel", "eager"), ("intel", "dask"), ("mips", "lazy"), ("dec", "lazy"), ("dec", "eager")],
)
def test_untouched_words_come_back_bit_for_bit(tmp_path: Path, processor: str, how: str) -> None:
    stored, path = _stored_and_file(tmp_path, processor)
    if how == "dask":
        pytest.importorskip("dask")
    ds = c3dxr.open_dataset(path, chunks={} if how == "dask" else None)
    c3dxr.to_c3d(ds.load() if how == "eager" else ds, tmp_path / "out.c3d")
    assert _words(tmp_path / "out.c3d").tobytes() == _words(path).tobytes()


def test_without_the_source_the_values_still_read_back_identical(tmp_path: Path) -> None:
    """The reason for keeping the words: encoded from the values alone (the source gone), some
    words change (collisions, by the arithmetic in the module docstring), yet every value
    read back is the same float32."""
    stored, path = _stored_and_file(tmp_path)
    ds = c3dxr.open_dataset(path).load()
    path.unlink()
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    changed = (_words(tmp_path / "out.c3d").view(np.uint32) != stored.view(np.uint32)).mean()
    assert 0.01 < changed < 0.3, changed
    back = c3dxr.open_dataset(tmp_path / "out.c3d").analogs.values
    assert back.tobytes() == ds.analogs.values.tobytes()


def test_edited_samples_are_encoded_and_the_rest_kept(tmp_path: Path) -> None:
    """Frames 100-149 of channel 5 edited: their words are value / factor (float64 division,
    rounded to float32, as encode_analogs does); every other word is the source's."""
    stored, path = _stored_and_file(tmp_path)
    ds = c3dxr.open_dataset(path).load()
    edited = ds.analogs.values.copy()
    edited[100:150, :, 5] += np.float32(1.5)
    ds["analogs"] = ds["analogs"].copy(data=edited)
    assert ds["analogs"].encoding.get(SOURCE_ENCODING) == str(path.resolve())
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    words = _words(tmp_path / "out.c3d")
    factor = (np.float64(ds["channel_scale"].values[5]) * 0.7).astype(np.float32).astype(np.float64)
    expected = stored.copy()
    expected[100:150, :, 5] = (edited[100:150, :, 5].astype(np.float64) / factor).astype(np.float32)
    assert words.tobytes() == expected.tobytes()


FLOAT_ROWS = [row for row in corpus_rows() if row["storage"] == "float" and row["n_analog_channels"] not in ("", "0")]


@pytest.mark.parametrize("row", corpus_params(FLOAT_ROWS))
def test_corpus_float_rewrites_keep_every_analog_word(row: dict[str, str], tmp_path: Path) -> None:
    c3dxr.to_c3d(open_corpus(row), tmp_path / "out.c3d")
    assert _words(tmp_path / "out.c3d").tobytes() == _words(corpus_path(row)).tobytes()
