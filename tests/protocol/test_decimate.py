"""Rate decimation: averaging in physical units, property tests (docs/protocol.md 5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from inkface.protocol import NEUTRAL, PARAMETERS, Decimator, ProtocolError, decimate, quantise

LOW = np.array([p.low for p in PARAMETERS])
HIGH = np.array([p.high for p in PARAMETERS])


@st.composite
def streams(draw: st.DrawFn, untracked: bool = False) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(0, 60))
    unit = draw(hnp.arrays(np.float64, (n, 10), elements=st.floats(0, 1)))
    values = LOW + unit * (HIGH - LOW)
    tracked = draw(hnp.arrays(np.bool_, (n,))) if untracked else np.ones(n, bool)
    return values, tracked


factors = st.integers(1, 5)


@settings(max_examples=200)
@given(st.integers(0, 50), factors, hnp.arrays(np.float64, (10,), elements=st.floats(-2, 2)))
def test_constant_in_constant_out(n: int, factor: int, value: np.ndarray) -> None:
    out, tracked = decimate(np.tile(value, (n, 1)), None, factor)
    assert out.shape == (n // factor, 10) and tracked.all()
    assert np.allclose(out, value, rtol=0, atol=1e-12)


@settings(max_examples=200)
@given(streams(), factors)
def test_count_and_mean_preserved(stream: tuple[np.ndarray, np.ndarray], factor: int) -> None:
    values, tracked = stream
    out, out_tracked = decimate(values, tracked, factor)
    assert len(out) == len(values) // factor == len(out_tracked)
    if len(out):
        used = values[: len(out) * factor]
        assert np.allclose(out.mean(axis=0), used.mean(axis=0), atol=1e-9)


@settings(max_examples=200)
@given(streams(untracked=True), factors)
def test_untracked_frames_inside_a_group(
    stream: tuple[np.ndarray, np.ndarray], factor: int
) -> None:
    values, tracked = stream
    out, out_tracked = decimate(values, tracked, factor)
    for g in range(len(out)):
        group = slice(g * factor, (g + 1) * factor)
        good = values[group][tracked[group]]
        assert out_tracked[g] == (len(good) > 0)
        if len(good):
            assert np.allclose(out[g], good.mean(axis=0))
        else:
            assert np.isnan(out[g]).all()


@settings(max_examples=100)
@given(streams(untracked=True), factors)
def test_streaming_decimator_matches_the_batch_function(
    stream: tuple[np.ndarray, np.ndarray], factor: int
) -> None:
    values, tracked = stream
    decimator = Decimator(factor)
    results = [r for v, t in zip(values, tracked, strict=True) if (r := decimator.push(v, bool(t)))]
    out, out_tracked = decimate(values, tracked, factor)
    assert [r[1] for r in results] == out_tracked.tolist()
    for (value, ok), expected in zip(results, out, strict=True):
        if ok:
            assert np.allclose(value, expected)


def test_pairs_and_triples_average_before_quantisation() -> None:
    a = NEUTRAL.copy()
    b = NEUTRAL.copy()
    a[7], b[7] = 0.80, 0.81  # one code apart after averaging only in physical units
    out, _ = decimate(np.array([a, b]), None, 2)
    assert out[0, 7] == pytest.approx(0.805)
    assert quantise(out[0])[7] == quantise(np.full(10, 0.805))[7]
    out, _ = decimate(np.array([a, b, b, a, a, a, b]), None, 3)
    assert out.shape == (2, 10)
    assert out[0, 7] == pytest.approx((0.80 + 0.81 + 0.81) / 3)


def test_nan_rows_are_untracked_and_bad_input_is_refused() -> None:
    values = np.tile(NEUTRAL, (4, 1))
    values[1] = np.nan
    out, tracked = decimate(values, None, 2)
    assert tracked.tolist() == [True, True] and np.allclose(out, NEUTRAL)
    with pytest.raises(ProtocolError, match="decimation factor is 0"):
        decimate(values, None, 0)
    with pytest.raises(ProtocolError, match="shape"):
        decimate(np.zeros((4, 9)), None, 2)
    with pytest.raises(ProtocolError, match="NaN"):
        Decimator(2).push(values[1], True)
