"""velcontact.signal against scipy.signal."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc
from scipy import signal as sp
from velcontact import signal


@pytest.mark.parametrize("order", [1, 2])
def test_butterworth_matches_scipy_and_is_minus_3_db_at_cutoff(order: int) -> None:
    fc, fs = 142.0, 4000.0  # the paper's Velocity(q, qdot) filter
    f = signal.LowPass(order, fc, fs, channels=3)
    b, a = f.coefficients
    bs, as_ = sp.butter(order, fc, fs=fs)
    np.testing.assert_allclose(b[: order + 1], bs, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a[: order + 1], as_, rtol=1e-12, atol=1e-15)
    w, h = sp.freqz(b[: order + 1], a[: order + 1], worN=[fc], fs=fs)
    np.testing.assert_allclose(20 * np.log10(np.abs(h)), -3.0103, atol=1e-3)
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=(500, 3)), axis=0)
    y = f.filter(x)
    # Primed at the first sample: scipy's lfilter with the steady-state zi.
    zi = sp.lfilter_zi(bs, as_)
    ref = np.column_stack([sp.lfilter(bs, as_, x[:, c], zi=zi * x[0, c])[0] for c in range(3)])
    np.testing.assert_allclose(y, ref, rtol=1e-10, atol=1e-10)
    # Streaming continues where the batch left off.
    f.reset()
    y2 = np.array([f.step(row) for row in x])
    np.testing.assert_allclose(y2, ref, rtol=1e-10, atol=1e-10)


def test_quantization_and_finite_differences() -> None:
    res = 2 * np.pi / 2**16
    q = np.array([[0.3, -1.2], [0.31, -1.19]])
    qq = signal.quantize(q, 16)
    assert qq.shape == q.shape and np.all(np.abs(qq - q) <= res / 2 + 1e-15)
    np.testing.assert_allclose(qq / res, np.round(qq / res), atol=1e-9)
    t = np.arange(100) * 0.002
    x = np.column_stack([np.sin(t), t**2])
    xd = signal.finite_difference(x, t, window=10)
    assert xd.shape == (100, 2)
    np.testing.assert_allclose(xd[50], [(np.sin(t[50]) - np.sin(t[40])) / 0.02, (t[50] ** 2 - t[40] ** 2) / 0.02])
    fd = signal.FiniteDifference(10, channels=2)
    stream = np.array([fd.step(t[k], x[k]) for k in range(100)])
    np.testing.assert_allclose(stream, xd, rtol=0, atol=1e-12)
    with pytest.raises(vc.InvalidInputError, match="cutoff_hz"):
        signal.LowPass(2, 3000.0, 4000.0)
    with pytest.raises(vc.InvalidInputError, match="order"):
        signal.LowPass(3, 10.0, 4000.0)
    with pytest.raises(vc.InvalidInputError, match="increasing"):
        signal.finite_difference(x, np.zeros(100))
