//! A small seeded generator (SplitMix64) for sampling: deterministic across
//! platforms and thread counts, and no dependency.

/// SplitMix64's state increment (the golden ratio in 64 bits).
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function of a state.
#[inline(always)]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The high 53 of 64 random bits as a uniform in `[0, 1)`.
#[inline(always)]
fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// SplitMix64 (Steele, Lea and Flood 2014): 64-bit state, full period.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed; equal seeds give equal streams.
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x5851_F42D_4C95_7F2D)
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GAMMA);
        mix(self.0)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        unit(self.next_u64())
    }
}

/// One ziggurat draw from 64 random bits: the layer `i` (low 8 bits), the
/// position `u` in `[-1, 1)` (high 53 bits) and the candidate `u X[i]`.
#[inline(always)]
fn layer_draw(bits: u64, z: &Ziggurat) -> (usize, f64, f64) {
    let i = (bits & 0xff) as usize;
    let u = 2.0 * unit(bits) - 1.0;
    (i, u, u * z.x[i])
}

/// Generators drawn together by [`SplitMix64::normal3_lanes`].
pub const NORMAL_LANES: usize = 8;

/// Layers of the ziggurat: `X[i]` the right edge of layer `i` (`X[0] = V /
/// f(R)` for the base strip with its tail, `X[1] = R`, `X[256] = 0`) and
/// `F[i] = f(X[i])`, `f(x) = exp(-x^2 / 2)`.
struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

/// The start of the tail and the area of each layer, for 256 layers
/// (Marsaglia and Tsang 2000; Doornik 2005).
const ZIG_R: f64 = 3.654_152_885_361_009;
const ZIG_V: f64 = 0.004_928_673_233_99;

static ZIGGURAT: std::sync::LazyLock<Ziggurat> = std::sync::LazyLock::new(|| {
    let f = |x: f64| (-0.5 * x * x).exp();
    let mut x = [0.0; 257];
    x[0] = ZIG_V / f(ZIG_R);
    x[1] = ZIG_R;
    for i in 1..255 {
        x[i + 1] = (-2.0 * (ZIG_V / x[i] + f(x[i])).ln()).sqrt();
    }
    x[256] = 0.0;
    let mut fx = [0.0; 257];
    for i in 0..257 {
        fx[i] = f(x[i]);
    }
    Ziggurat { x, f: fx }
});

impl SplitMix64 {
    /// A standard normal draw by the ziggurat method (Marsaglia and Tsang
    /// 2000, 256 layers, as in `rand_distr`): one 64-bit draw and a
    /// comparison for 98.8% of the draws, a second uniform or the tail
    /// (Marsaglia's exponential method beyond `R`) for the rest. The low 8
    /// bits pick the layer, the high 53 the position in it.
    #[inline]
    pub fn normal(&mut self) -> f64 {
        self.normal_in(&ZIGGURAT)
    }

    /// Three standard normal draws, in order (the table looked up once).
    #[inline]
    pub fn normal3(&mut self) -> [f64; 3] {
        let z = &*ZIGGURAT;
        let a = self.normal_in(z);
        let b = self.normal_in(z);
        [a, b, self.normal_in(z)]
    }

    /// [`SplitMix64::normal3`] for [`NORMAL_LANES`] generators at once,
    /// through the ziggurat's fast path only: `out[l]` holds generator
    /// `l`'s three draws, and bit `l` of the result is set where one of
    /// them left the fast path, in which case `out[l]` and `gens[l]` are
    /// not what [`SplitMix64::normal3`] gives (draw that lane again from a
    /// copy of its generator). Elsewhere they are, to the bit: the same
    /// integer and floating-point operations, in lanes, so a compiler can
    /// vectorize them (64-bit multiplies, table gathers).
    #[inline(always)]
    pub fn normal3_lanes(
        gens: &mut [SplitMix64; NORMAL_LANES],
        out: &mut [[f64; 3]; NORMAL_LANES],
    ) -> u32 {
        let z = &*ZIGGURAT;
        let mut st = [0u64; NORMAL_LANES];
        for (s, g) in st.iter_mut().zip(gens.iter()) {
            *s = g.0;
        }
        let mut miss = [false; NORMAL_LANES];
        for d in 0..3 {
            for l in 0..NORMAL_LANES {
                st[l] = st[l].wrapping_add(GAMMA);
                let (i, _, x) = layer_draw(mix(st[l]), z);
                // (`x` is finite: no NaN to negate the test.)
                miss[l] |= x.abs() >= z.x[i + 1];
                out[l][d] = x;
            }
        }
        for (g, s) in gens.iter_mut().zip(st) {
            g.0 = s;
        }
        miss.iter()
            .enumerate()
            .fold(0, |m, (l, &x)| m | ((x as u32) << l))
    }

    #[inline(always)]
    fn normal_in(&mut self, z: &Ziggurat) -> f64 {
        let (i, u, x) = layer_draw(self.next_u64(), z);
        // The fast path, inlined; the rest (1.2% of draws) is not.
        if x.abs() < z.x[i + 1] {
            return x;
        }
        self.normal_slow(z, i, u, x)
    }

    /// The rest of [`SplitMix64::normal`] after a first draw `(i, u, x)`
    /// that missed its layer's core.
    #[cold]
    #[inline(never)]
    fn normal_slow(&mut self, z: &Ziggurat, mut i: usize, mut u: f64, mut x: f64) -> f64 {
        loop {
            if x.abs() < z.x[i + 1] {
                return x;
            }
            if i == 0 {
                // The tail beyond R.
                loop {
                    let a = (1.0 - self.uniform()).ln() / ZIG_R;
                    let b = (1.0 - self.uniform()).ln();
                    if -2.0 * b >= a * a {
                        return if u < 0.0 { a - ZIG_R } else { ZIG_R - a };
                    }
                }
            }
            if z.f[i + 1] + (z.f[i] - z.f[i + 1]) * self.uniform() < (-0.5 * x * x).exp() {
                return x;
            }
            (i, u, x) = layer_draw(self.next_u64(), z);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_draws_are_the_scalar_draws_where_they_stay_on_the_fast_path() {
        let (mut lanes, mut missed) = (0, 0);
        let mut out = [[0.0; 3]; NORMAL_LANES];
        for g in 0..4000u64 {
            let mut gens: [SplitMix64; NORMAL_LANES] =
                std::array::from_fn(|l| SplitMix64::new(g * 977 + l as u64));
            let before = gens.clone();
            let miss = SplitMix64::normal3_lanes(&mut gens, &mut out);
            for l in 0..NORMAL_LANES {
                let mut r = before[l].clone();
                let want = r.normal3();
                lanes += 1;
                if miss >> l & 1 == 1 {
                    missed += 1;
                    // A flagged lane really left the fast path: its scalar
                    // draws took more bits.
                    let mut fast = before[l].clone();
                    (0..3).for_each(|_| {
                        fast.next_u64();
                    });
                    assert_ne!(fast.0, r.0, "lane {l} of {g} flagged but fast");
                } else {
                    assert_eq!(out[l].map(f64::to_bits), want.map(f64::to_bits));
                    assert_eq!(gens[l].0, r.0);
                }
            }
        }
        // Three draws, each off the fast path 1.2% of the time.
        let frac = missed as f64 / lanes as f64;
        assert!((0.02..0.06).contains(&frac), "{frac}");
    }

    #[test]
    fn ziggurat_layers_close_and_draws_are_standard_normal() {
        let z = &*ZIGGURAT;
        // The recursion ends at the top: the last layer's edge is small
        // and its area, like every layer's, is V.
        assert!(z.x[255] > 0.0 && z.x[255] < 0.3, "{}", z.x[255]);
        let area = z.x[255] * (1.0 - z.f[255]);
        assert!((area - ZIG_V).abs() < 1e-9 * 4.0, "{area}");
        let mut r = SplitMix64::new(3);
        let n = 400_000;
        let v: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.05, "kurtosis {kurt}");
        // Against the normal CDF at a few points (Kolmogorov-Smirnov-like).
        let cdf = |x: f64| 0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2));
        for t in [-3.0, -2.0, -1.0, -0.3, 0.0, 0.5, 1.5, 2.5, 3.7] {
            let frac = v.iter().filter(|&&x| x < t).count() as f64 / n as f64;
            assert!(
                (frac - cdf(t)).abs() < 3e-3,
                "P(x < {t}) = {frac} vs {}",
                cdf(t)
            );
        }
        // The tail beyond R is drawn.
        assert!(v.iter().any(|x| x.abs() > ZIG_R));
    }

    /// erf by Abramowitz and Stegun 7.1.26 (|error| < 1.5e-7).
    fn erf(x: f64) -> f64 {
        let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
        let y = 1.0
            - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736)
                * t
                + 0.254_829_592)
                * t
                * (-x * x).exp();
        if x >= 0.0 { y } else { -y }
    }
}
