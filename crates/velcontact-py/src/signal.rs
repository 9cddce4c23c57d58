//! `velcontact.signal`: quantization, finite differences, low-pass filters.

use std::sync::Mutex;

use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::state;
use velcontact_core::signal as sig;

use crate::arrays::{AnyArray, data, rows, vector};
use crate::errors::{IntoPy, invalid};

fn reshape_like<'py>(py: Python<'py>, v: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, v)
        .reshape(shape.to_vec())?
        .into_any())
}

/// Rounds ``x`` (any shape, rad) to a ``bits``-bit encoder's resolution
/// ``2 pi / 2**bits``.
#[pyfunction]
pub fn quantize<'py>(py: Python<'py>, x: AnyArray<'py>, bits: u32) -> PyResult<Bound<'py, PyAny>> {
    if bits == 0 || bits > 52 {
        return Err(invalid("bits", "1 to 52", format!("{bits}")));
    }
    let (s, d) = data(&x);
    reshape_like(py, d.iter().map(|v| sig::quantize(*v, bits)).collect(), &s)
}

/// Causal finite differences of ``x`` ``(T, n)`` at times ``t`` ``(T,)``
/// over ``window`` samples (``xd[k] = (x[k] - x[k-w]) / (t[k] - t[k-w])``).
#[pyfunction]
#[pyo3(signature = (x, t, *, window = 1))]
pub fn finite_difference<'py>(
    py: Python<'py>,
    x: AnyArray<'py>,
    t: AnyArray<'py>,
    window: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let nt = t.shape().first().copied().unwrap_or(0);
    let tv = vector("t", &t, nt)?;
    let (s, _) = data(&x);
    let n = s.get(1).copied().unwrap_or(0);
    let (_, xd) = rows("x", &x, n)?;
    let out = sig::finite_difference(&xd, &tv, n, window).py()?;
    reshape_like(py, out, &[nt, n])
}

/// A causal Butterworth low-pass of ``order`` 1 or 2, -3 dB at
/// ``cutoff_hz`` for samples at ``sample_rate_hz``, on ``channels``
/// channels (``scipy.signal.butter(order, cutoff_hz, fs=sample_rate_hz)``).
/// The first sample primes the state (steady state at that value).
#[pyclass(module = "velcontact.signal", frozen)]
pub struct LowPass {
    inner: Mutex<sig::LowPass>,
    channels: usize,
}

#[pymethods]
impl LowPass {
    #[new]
    #[pyo3(signature = (order, cutoff_hz, sample_rate_hz, *, channels = 1))]
    fn new(order: u32, cutoff_hz: f64, sample_rate_hz: f64, channels: usize) -> PyResult<Self> {
        Ok(Self {
            inner: Mutex::new(sig::LowPass::new(order, cutoff_hz, sample_rate_hz, channels).py()?),
            channels,
        })
    }

    /// ``(b, a)`` coefficient arrays, ``a[0] = 1``.
    #[getter]
    fn coefficients<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (b, a) = state::with(py, &self.inner, |f| f.coefficients());
        (PyArray1::from_slice(py, &b), PyArray1::from_slice(py, &a))
    }

    /// Filters one sample ``(channels,)``.
    fn step<'py>(&self, py: Python<'py>, x: AnyArray<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut v = vector("x", &x, self.channels)?.into_owned();
        state::with(py, &self.inner, |f| f.step(&mut v)).py()?;
        Ok(PyArray1::from_vec(py, v))
    }

    /// Filters ``(T, channels)`` samples, continuing from the current state.
    fn filter<'py>(&self, py: Python<'py>, x: AnyArray<'py>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.channels;
        let (t, d) = rows("x", &x, n)?;
        let mut v = d.into_owned();
        state::with_released(py, &self.inner, |f| f.filter_batch(&mut v)).py()?;
        reshape_like(py, v, &[t, n])
    }

    /// Forgets the state.
    fn reset(&self, py: Python<'_>) {
        state::with(py, &self.inner, |f| f.reset());
    }
}

/// Streaming causal finite differences over ``window`` samples on
/// ``channels`` channels (the batch form is ``finite_difference``).
#[pyclass(module = "velcontact.signal", frozen)]
pub struct FiniteDifference {
    inner: Mutex<sig::FiniteDifference>,
    n: usize,
}

#[pymethods]
impl FiniteDifference {
    #[new]
    #[pyo3(signature = (window, *, channels = 1))]
    fn new(window: usize, channels: usize) -> PyResult<Self> {
        Ok(Self {
            inner: Mutex::new(sig::FiniteDifference::new(window, channels).py()?),
            n: channels,
        })
    }

    /// Takes sample ``x`` ``(channels,)`` at time ``t`` (s); returns the
    /// derivative estimate ``(channels,)``.
    fn step<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        x: AnyArray<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = vector("x", &x, self.n)?.into_owned();
        let mut out = vec![0.0; self.n];
        state::with(py, &self.inner, |f| f.step(t, &x, &mut out)).py()?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Forgets the history.
    fn reset(&self, py: Python<'_>) {
        state::with(py, &self.inner, |f| f.reset());
    }
}
