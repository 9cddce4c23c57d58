//! Velocity estimation for logs without (good) velocities: causal finite
//! differences, low-pass filters, and encoder quantization for simulation.
//!
//! Filters are designed in closed form by the bilinear transform with
//! frequency prewarping, so the gain at the cutoff is exactly -3 dB
//! (`1/sqrt 2`) at the given sample rate, as `scipy.signal.butter(N, fc,
//! fs=fs)` designs them; for orders 1 and 2 that is ten lines, and a crate
//! (such as `biquad`, single-channel and without prewarped first-order
//! sections) would add a dependency for less. All filters are multi-channel
//! (one state per joint), causal, streaming, and allocation-free per sample.

use crate::{Error, Result};

/// Rounds `x` to the resolution of a `bits`-bit encoder over one turn:
/// `res = 2 pi / 2^bits` rad, `round(x / res) res`.
pub fn quantize(x: f64, bits: u32) -> f64 {
    let res = std::f64::consts::TAU / 2f64.powi(bits as i32);
    (x / res).round() * res
}

/// The resolution of a `bits`-bit encoder (rad): `2 pi / 2^bits`.
pub fn encoder_resolution(bits: u32) -> f64 {
    std::f64::consts::TAU / 2f64.powi(bits as i32)
}

/// Causal finite differences over `window` samples of a `(T, n)` row-major
/// signal `x` sampled at times `t` (s): `xd[k] = (x[k] - x[k-w]) / (t[k] -
/// t[k-w])`, with the window shortened at the start (`xd[0] = 0`).
pub fn finite_difference(x: &[f64], t: &[f64], n: usize, window: usize) -> Result<Vec<f64>> {
    if n == 0 || x.len() != t.len() * n {
        return Err(Error::dim(
            "x",
            format!("shape ({}, {n}) for {} times", t.len(), t.len()),
            format!("{} values", x.len()),
        ));
    }
    if window == 0 {
        return Err(Error::InvalidArgument {
            what: "window".into(),
            expected: "at least 1 sample".into(),
            got: "0".into(),
        });
    }
    crate::error::check_finite("x", x)?;
    crate::error::check_times("t", t)?;
    let mut out = vec![0.0; x.len()];
    for k in 1..t.len() {
        let j = k.saturating_sub(window);
        let dt = t[k] - t[j];
        for c in 0..n {
            out[k * n + c] = (x[k * n + c] - x[j * n + c]) / dt;
        }
    }
    Ok(out)
}

/// Streaming causal finite differences over `window` samples on `n`
/// channels: each [`FiniteDifference::step`] returns
/// `(x_k - x_{k-w}) / (t_k - t_{k-w})` (the window shortened at the start,
/// zero on the first sample), as [`finite_difference`] does in batch.
/// The ring buffer is allocated once.
#[derive(Clone, Debug)]
pub struct FiniteDifference {
    window: usize,
    n: usize,
    ring_x: Vec<f64>,
    ring_t: Vec<f64>,
    count: usize,
}

impl FiniteDifference {
    /// A differentiator over `window >= 1` samples on `channels` channels.
    pub fn new(window: usize, channels: usize) -> Result<Self> {
        if window == 0 || channels == 0 {
            return Err(Error::InvalidArgument {
                what: "window, channels".into(),
                expected: "at least 1 each".into(),
                got: format!("{window}, {channels}"),
            });
        }
        Ok(Self {
            window,
            n: channels,
            ring_x: vec![0.0; (window + 1) * channels],
            ring_t: vec![0.0; window + 1],
            count: 0,
        })
    }

    /// Forgets the history.
    pub fn reset(&mut self) {
        self.count = 0;
    }

    /// Takes the sample `x` (length `channels`) at time `t` and writes the
    /// derivative estimate into `out`.
    pub fn step(&mut self, t: f64, x: &[f64], out: &mut [f64]) -> Result<()> {
        crate::error::check_len("x", x, self.n)?;
        crate::error::check_len("out", out, self.n)?;
        crate::error::check_finite("x", x)?;
        let slots = self.window + 1;
        if self.count > 0 {
            let last = (self.count - 1) % slots;
            if t.is_nan() || t <= self.ring_t[last] {
                return Err(Error::InvalidArgument {
                    what: "t".into(),
                    expected: format!("a time after {}", self.ring_t[last]),
                    got: format!("{t}"),
                });
            }
        }
        let slot = self.count % slots;
        self.ring_t[slot] = t;
        self.ring_x[slot * self.n..(slot + 1) * self.n].copy_from_slice(x);
        self.count += 1;
        let back = (self.count - 1).min(self.window);
        if back == 0 {
            out.fill(0.0);
            return Ok(());
        }
        let old = (self.count - 1 - back) % slots;
        let dt = t - self.ring_t[old];
        for c in 0..self.n {
            out[c] = (x[c] - self.ring_x[old * self.n + c]) / dt;
        }
        Ok(())
    }
}

/// A causal low-pass Butterworth filter of order 1 or 2 on `n` channels,
/// as a direct-form II transposed biquad per channel.
#[derive(Clone, Debug)]
pub struct LowPass {
    b: [f64; 3],
    a: [f64; 3],
    z1: Vec<f64>,
    z2: Vec<f64>,
    primed: bool,
}

impl LowPass {
    /// A Butterworth low-pass of `order` (1 or 2) with -3 dB at `cutoff_hz`
    /// for samples at `sample_rate_hz`, on `channels` channels. With
    /// `K = tan(pi fc / fs)`: order 1 `b = [K, K] / (1 + K)`,
    /// `a = [1, (K - 1) / (K + 1)]`; order 2 `b = [K^2, 2K^2, K^2] / D`,
    /// `a = [1, 2 (K^2 - 1) / D, (1 - sqrt2 K + K^2) / D]`,
    /// `D = 1 + sqrt2 K + K^2`.
    pub fn new(order: u32, cutoff_hz: f64, sample_rate_hz: f64, channels: usize) -> Result<Self> {
        if !(sample_rate_hz > 0.0 && sample_rate_hz.is_finite()) {
            return Err(Error::InvalidArgument {
                what: "sample_rate_hz".into(),
                expected: "a positive rate".into(),
                got: format!("{sample_rate_hz}"),
            });
        }
        if !(cutoff_hz > 0.0 && cutoff_hz < 0.5 * sample_rate_hz) {
            return Err(Error::InvalidArgument {
                what: "cutoff_hz".into(),
                expected: format!(
                    "a frequency in (0, {}) Hz (below Nyquist)",
                    0.5 * sample_rate_hz
                ),
                got: format!("{cutoff_hz}"),
            });
        }
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let (b, a) = match order {
            1 => {
                let d = 1.0 + k;
                ([k / d, k / d, 0.0], [1.0, (k - 1.0) / d, 0.0])
            }
            2 => {
                let s2 = std::f64::consts::SQRT_2;
                let d = 1.0 + s2 * k + k * k;
                let b0 = k * k / d;
                (
                    [b0, 2.0 * b0, b0],
                    [1.0, 2.0 * (k * k - 1.0) / d, (1.0 - s2 * k + k * k) / d],
                )
            }
            o => {
                return Err(Error::InvalidArgument {
                    what: "order".into(),
                    expected: "1 or 2".into(),
                    got: format!("{o}"),
                });
            }
        };
        Ok(Self {
            b,
            a,
            z1: vec![0.0; channels],
            z2: vec![0.0; channels],
            primed: false,
        })
    }

    /// The numerator and denominator coefficients `(b, a)`, `a[0] = 1`.
    pub fn coefficients(&self) -> ([f64; 3], [f64; 3]) {
        (self.b, self.a)
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.z1.len()
    }

    /// Forgets the state; the next sample primes it (steady state at that
    /// value, so a filter started on a constant signal outputs it at once).
    pub fn reset(&mut self) {
        self.primed = false;
    }

    /// Filters one sample of every channel in place.
    pub fn step(&mut self, x: &mut [f64]) -> Result<()> {
        crate::error::check_len("x", x, self.z1.len())?;
        crate::error::check_finite("x", x)?;
        let (b, a) = (self.b, self.a);
        if !self.primed {
            // Steady state for a constant input u: y = u (unit DC gain).
            for (c, &u) in x.iter().enumerate() {
                self.z2[c] = (b[2] - a[2]) * u;
                self.z1[c] = (b[1] - a[1]) * u + self.z2[c];
            }
            self.primed = true;
        }
        for (c, v) in x.iter_mut().enumerate() {
            let u = *v;
            let y = b[0] * u + self.z1[c];
            self.z1[c] = b[1] * u - a[1] * y + self.z2[c];
            self.z2[c] = b[2] * u - a[2] * y;
            *v = y;
        }
        Ok(())
    }

    /// Filters a `(T, channels)` row-major signal in place, sample by sample.
    pub fn filter_batch(&mut self, x: &mut [f64]) -> Result<()> {
        let n = self.channels();
        if n == 0 || x.len() % n != 0 {
            return Err(Error::dim(
                "x",
                format!("a multiple of {n} values (T, {n})"),
                format!("{} values", x.len()),
            ));
        }
        for row in x.chunks_mut(n) {
            self.step(row)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_at_cutoff_is_minus_3_db() {
        for order in [1, 2] {
            let (fc, fs) = (142.0, 4000.0);
            let f = LowPass::new(order, fc, fs, 1).unwrap();
            let (b, a) = f.coefficients();
            let w = std::f64::consts::TAU * fc / fs;
            let h = |c: &[f64; 3]| {
                let (re, im) = (0..3).fold((0.0, 0.0), |(r, i), k| {
                    (
                        r + c[k] * (w * k as f64).cos(),
                        i - c[k] * (w * k as f64).sin(),
                    )
                });
                (re * re + im * im).sqrt()
            };
            let gain = h(&b) / h(&a);
            assert!(
                (gain - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12,
                "order {order}: {gain}"
            );
        }
    }

    #[test]
    fn constant_input_passes_and_quantization_rounds() {
        let mut f = LowPass::new(2, 10.0, 1000.0, 2).unwrap();
        for _ in 0..5 {
            let mut x = [1.5, -2.0];
            f.step(&mut x).unwrap();
            assert!((x[0] - 1.5).abs() < 1e-12 && (x[1] + 2.0).abs() < 1e-12);
        }
        let r = encoder_resolution(16);
        assert_eq!(quantize(r * 3.4, 16), r * 3.0);
        assert!(LowPass::new(3, 10.0, 1000.0, 1).is_err());
        assert!(LowPass::new(2, 600.0, 1000.0, 1).is_err());
    }

    #[test]
    fn finite_difference_of_a_line_is_its_slope() {
        let t: Vec<f64> = (0..20).map(|k| k as f64 * 0.01).collect();
        let x: Vec<f64> = t.iter().flat_map(|&s| [2.0 * s, -s + 1.0]).collect();
        let d = finite_difference(&x, &t, 2, 5).unwrap();
        for k in 1..20 {
            assert!((d[2 * k] - 2.0).abs() < 1e-9 && (d[2 * k + 1] + 1.0).abs() < 1e-9);
        }
        assert!(finite_difference(&x, &t, 2, 0).is_err());
        // Streaming gives the batch's values.
        let mut fd = FiniteDifference::new(5, 2).unwrap();
        let mut out = [0.0; 2];
        for k in 0..20 {
            fd.step(t[k], &x[2 * k..2 * k + 2], &mut out).unwrap();
            assert_eq!(out, [d[2 * k], d[2 * k + 1]]);
        }
    }
}
