//! The per-sample evidence of one step, as log-likelihoods.
//!
//! * **Torque** (eq. 3-4 of the torque-based method, with friction): for a
//!   sample `c` with outward normal `n` on link `L`, the point Jacobian is
//!   `J_c = E J_L` with `E = [I, -hat(c)]` and `J_L` the LOCAL Jacobian
//!   (`6 x nv`, rows `[v; w]`). With the torques and Jacobian columns
//!   whitened by each joint's noise (`tau_j / sigma_j`, `J_j / sigma_j`),
//!   `s = J tau` and `G = J J^T` make the squared residual of a force `f`
//!   (link frame, pushing into the link)
//!   `|tau - J_c^T f|^2 = |tau|^2 - 2 f . b + f^T P f`, with `b = E s` and
//!   `P = E G E^T` (3x3): independent of `nv`. `f` ranges over the cone
//!   `{f : -f . n >= |f_t| / mu}`: the unconstrained optimum `P^-1 b` when
//!   inside, else the best generator of the cone's surface (a scan of its
//!   angle refined by golden section).
//! * **Velocity** (eq. 8): `c_n = a . V`, `a = [n; c x n]`, is
//!   `N(0, sigma_v^2)` at a contact, with `sigma_v` a fraction of the
//!   link's largest point speed plus a floor.
//!
//! Each density is mixed with an outlier density of weight `eps`, so one
//! bad step costs a bounded amount.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::spatial::hat;

/// Past this squared residual the torque likelihood is at its outlier
/// floor to within `e^-10` of it for any `eps >= 1e-3`, so the cone
/// refinement is skipped.
const TORQUE_CUT: f64 = 2.0 * 6.91 + 20.0;

/// The torque fit's per-step constants for one link: `s = J tau`, the
/// blocks of `G = J J^T`, `|tau|^2` (all whitened).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct TorqueFit {
    pub s: Vector6<f64>,
    pub g: Matrix6<f64>,
    pub t2: f64,
}

impl TorqueFit {
    /// The best force at `(c, n)` in the cone of `mu` and its squared
    /// residual. The force is in the link frame (N).
    pub(super) fn fit(&self, c: &Vector3<f64>, n: &Vector3<f64>, mu: f64) -> (f64, Vector3<f64>) {
        let sv = Vector3::new(self.s[0], self.s[1], self.s[2]);
        let sw = Vector3::new(self.s[3], self.s[4], self.s[5]);
        let b = sv - c.cross(&sw);
        let a = self.g.fixed_view::<3, 3>(0, 0).into_owned();
        let bb = self.g.fixed_view::<3, 3>(0, 3).into_owned();
        let d = self.g.fixed_view::<3, 3>(3, 3).into_owned();
        let ch = hat(c);
        // E G E^T with E = [I, -C], C^T = -C.
        let p: Matrix3<f64> = a + bb * ch - ch * bb.transpose() - ch * d * ch;
        let resid = |f: &Vector3<f64>| self.t2 - 2.0 * f.dot(&b) + f.dot(&(p * f));
        let tr = p.trace().max(1e-300);
        let reg = p + Matrix3::identity() * (1e-9 * tr);
        let f0 = reg
            .cholesky()
            .map(|ch| ch.solve(&b))
            .unwrap_or_else(Vector3::zeros);
        if in_cone(&f0, n, mu) {
            return (resid(&f0).max(0.0), f0);
        }
        let r0 = resid(&f0);
        if r0 > TORQUE_CUT {
            // Far outside the fit either way: the floor of the likelihood.
            return (r0.max(0.0), Vector3::zeros());
        }
        // The optimum is on the cone's surface (or at its apex): along a
        // generator g(th) = -n + mu (cos th t1 + sin th t2), the best
        // magnitude is (b . g)^+ / (g^T P g), leaving t2 - ((b . g)^+)^2 /
        // (g^T P g). Both are quadratics in (1, cos th, sin th), whose
        // coefficients are taken once; a scan of the angle, then
        // golden-section refinement with each point's cosine and sine from
        // its bracket's by angle addition (no trigonometric call).
        let (t1, t2v) = crate::spatial::tangent_basis(n);
        let (pn, p1, p2) = (p * n, p * t1, p * t2v);
        let (bn, b1, b2) = (b.dot(n), b.dot(&t1), b.dot(&t2v));
        let (nn, n1, n2) = (n.dot(&pn), n.dot(&p1), n.dot(&p2));
        let (q11, q12, q22) = (t1.dot(&p1), t1.dot(&p2), t2v.dot(&p2));
        let gain = |(co, si): (f64, f64)| {
            let bg = (mu * (b1 * co + b2 * si) - bn).max(0.0);
            let gpg = (nn - 2.0 * mu * (co * n1 + si * n2)
                + mu * mu * (co * co * q11 + 2.0 * co * si * q12 + si * si * q22))
                .max(1e-300);
            bg * bg / gpg
        };
        let force = |(co, si): (f64, f64)| {
            let g = -n + (t1 * co + t2v * si) * mu;
            let bg = b.dot(&g).max(0.0);
            let gpg = g.dot(&(p * g)).max(1e-300);
            g * (bg / gpg)
        };
        let rot =
            |(c0, s0): (f64, f64), (ca, sa): (f64, f64)| (c0 * ca - s0 * sa, s0 * ca + c0 * sa);
        let (mut best_i, mut best) = (0, f64::NEG_INFINITY);
        for (i, &cs) in SCAN.iter().enumerate() {
            let v = gain(cs);
            if v > best {
                best = v;
                best_i = i;
            }
        }
        // The bracket [lo, lo + w], w = 2 step: the scan's neighbours of
        // its best angle; x1 = lo + PHI^2 w, x2 = lo + PHI w.
        let widths = golden_widths();
        let inv_step = (SCAN[1].0, -SCAN[1].1);
        let mut lo = rot(SCAN[best_i], inv_step);
        let (mut k, mut x1, mut x2) = (0, rot(lo, widths[2]), rot(lo, widths[1]));
        let (mut v1, mut v2) = (gain(x1), gain(x2));
        for _ in 0..GOLDEN_STEPS {
            if v1 < v2 {
                // [x1, hi]: the old x2 is the new x1.
                lo = x1;
                x1 = x2;
                v1 = v2;
                x2 = rot(lo, widths[k + 2]);
                v2 = gain(x2);
            } else {
                // [lo, x2]: the old x1 is the new x2.
                x2 = x1;
                v2 = v1;
                x1 = rot(lo, widths[k + 3]);
                v1 = gain(x1);
            }
            k += 1;
        }
        let (v, cs) = if v1 > v2 { (v1, x1) } else { (v2, x2) };
        let (v, cs) = if v >= best {
            (v, cs)
        } else {
            (best, SCAN[best_i])
        };
        ((self.t2 - v).max(0.0), force(cs))
    }
}

/// The cone fit's scan: the cosine and sine of 12 angles, 30 degrees
/// apart.
const SCAN: [(f64, f64); 12] = {
    const H: f64 = 0.866_025_403_784_438_6; // sqrt(3) / 2
    [
        (1.0, 0.0),
        (H, 0.5),
        (0.5, H),
        (0.0, 1.0),
        (-0.5, H),
        (-H, 0.5),
        (-1.0, 0.0),
        (-H, -0.5),
        (-0.5, -H),
        (0.0, -1.0),
        (0.5, -H),
        (H, -0.5),
    ]
};

/// Golden-section steps after the scan: the bracket shrinks to
/// `0.618^16` of its 60 degrees, 0.03 degrees.
const GOLDEN_STEPS: usize = 16;

/// The cosine and sine of `PHI^k w0`, `w0` the scan's bracket (60
/// degrees), for `k` up to the last golden-section step's.
fn golden_widths() -> &'static [(f64, f64); GOLDEN_STEPS + 3] {
    static W: std::sync::OnceLock<[(f64, f64); GOLDEN_STEPS + 3]> = std::sync::OnceLock::new();
    W.get_or_init(|| {
        const PHI: f64 = 0.618_033_988_749_894_8;
        let w0 = 2.0 * std::f64::consts::TAU / SCAN.len() as f64;
        std::array::from_fn(|k| {
            let a = w0 * PHI.powi(k as i32);
            (a.cos(), a.sin())
        })
    })
}

/// Whether `f` pushes into the surface of outward normal `n` within the
/// friction cone of `mu`.
fn in_cone(f: &Vector3<f64>, n: &Vector3<f64>, mu: f64) -> bool {
    let fnorm = -f.dot(n);
    fnorm >= 0.0 && (f + n * fnorm).norm() <= mu * fnorm
}

/// The log of a density `p` mixed with the outlier density `floor`:
/// `ln(eps floor + (1 - eps) p)`, computed from `ln p` without underflow.
#[inline]
pub(super) fn robust_ln(ln_p: f64, eps: f64, ln_floor: f64) -> f64 {
    let a = eps.ln() + ln_floor;
    let b = (1.0 - eps).ln() + ln_p;
    let (hi, lo) = if a > b { (a, b) } else { (b, a) };
    hi + (lo - hi).exp().ln_1p()
}

/// `ln Phi(x)`, the standard normal distribution function, for eq. 9's
/// probability that a point was approaching.
pub(super) fn ln_normal_cdf(x: f64) -> f64 {
    if x > -5.0 {
        (0.5 * erfc(-x / std::f64::consts::SQRT_2)).ln()
    } else {
        // Mills' ratio asymptote.
        -0.5 * x * x - (-x).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
    }
}

/// The complementary error function (Numerical Recipes' Chebyshev fit,
/// relative error below 1.2e-7), enough for a likelihood.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full-rank 6 x 7 matrix of pseudo-random entries in [-1, 1).
    fn jacobian() -> nalgebra::DMatrix<f64> {
        let mut x = 0x2545_F491_4F6C_DD1Du64;
        nalgebra::DMatrix::from_fn(6, 7, |_, _| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
    }

    fn fit_for(j: &nalgebra::DMatrix<f64>, tau: &nalgebra::DVector<f64>) -> TorqueFit {
        let s6 = j * tau;
        let g6 = j * j.transpose();
        TorqueFit {
            s: Vector6::from_iterator(s6.iter().copied()),
            g: Matrix6::from_iterator(g6.iter().copied()),
            t2: tau.norm_squared(),
        }
    }

    #[test]
    fn exact_force_in_the_cone_is_recovered() {
        // A random 6 x 7 Jacobian; the force pushes into n within the cone.
        let j = jacobian();
        let c = Vector3::new(0.05, -0.02, 0.1);
        let n = Vector3::new(0.0, 1.0, 0.0);
        let f = Vector3::new(0.3, -2.0, 0.4);
        let mut e = nalgebra::DMatrix::<f64>::zeros(3, 6);
        e.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
        e.view_mut((0, 3), (3, 3)).copy_from(&(-hat(&c)));
        let jc = &e * &j;
        let tau = jc.transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
        let fit = fit_for(&j, &tau);
        let (r2, got) = fit.fit(&c, &n, 0.5);
        assert!(r2 < 1e-8 * fit.t2, "{r2}");
        assert!((got - f).norm() < 1e-6, "{got}");
    }

    #[test]
    fn a_pulling_force_is_not_explained() {
        let j = jacobian();
        let c = Vector3::new(0.05, -0.02, 0.1);
        let n = Vector3::new(0.0, 1.0, 0.0);
        let f = Vector3::new(0.0, 2.0, 0.0); // pulls: outside the cone
        let mut e = nalgebra::DMatrix::<f64>::zeros(3, 6);
        e.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
        e.view_mut((0, 3), (3, 3)).copy_from(&(-hat(&c)));
        let tau = (&e * &j).transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
        let fit = fit_for(&j, &tau);
        let (r2, got) = fit.fit(&c, &n, 0.5);
        assert!(in_cone(&got, &n, 0.5 + 1e-9) || got.norm() < 1e-12);
        // The best cone force is at most as good as zero force, and here
        // it cannot do better than explaining nothing.
        assert!(r2 <= fit.t2 + 1e-9);
        assert!(r2 > 0.5 * fit.t2, "{r2} {}", fit.t2);
    }

    #[test]
    fn no_cone_force_fits_better_than_the_fit() {
        // Torques no cone force explains exactly: the fit's residual is at
        // most that of every force of a dense sample of the cone.
        let j = jacobian();
        let tau = nalgebra::DVector::from_fn(7, |i, _| (i as f64 * 1.7).sin());
        let fit = fit_for(&j, &tau);
        let c = Vector3::new(0.02, 0.07, -0.03);
        let n = Vector3::new(0.6, 0.0, 0.8);
        let (r2, f) = fit.fit(&c, &n, 0.4);
        assert!(in_cone(&f, &n, 0.4 + 1e-9) || f.norm() < 1e-12);
        let mut e = nalgebra::DMatrix::<f64>::zeros(3, 6);
        e.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
        e.view_mut((0, 3), (3, 3)).copy_from(&(-hat(&c)));
        let jc = &e * &j;
        let resid = |g: &Vector3<f64>| {
            (&tau - jc.transpose() * nalgebra::DVector::from_column_slice(g.as_slice()))
                .norm_squared()
        };
        assert!((resid(&f) - r2).abs() < 1e-9 * (1.0 + r2));
        let t1 = n.cross(&Vector3::y()).normalize();
        let t2 = n.cross(&t1);
        for a in 0..72 {
            let th = a as f64 * std::f64::consts::TAU / 72.0;
            for rr in 0..=10 {
                let dir = -n + (t1 * th.cos() + t2 * th.sin()) * (0.4 * rr as f64 / 10.0);
                for m in 0..=40 {
                    let g = dir * (m as f64 * 0.25);
                    assert!(resid(&g) >= r2 - 1e-9, "{} < {r2}", resid(&g));
                }
            }
        }
    }

    #[test]
    fn normal_cdf_matches_known_values() {
        assert!((ln_normal_cdf(0.0) - 0.5f64.ln()).abs() < 1e-6);
        assert!((ln_normal_cdf(1.0) - 0.841_344_746f64.ln()).abs() < 1e-6);
        assert!((ln_normal_cdf(-3.0) - 0.001_349_898f64.ln()).abs() < 1e-5);
        assert!((ln_normal_cdf(-6.0) - (9.865_876e-10f64).ln()).abs() < 0.05);
    }

    #[test]
    fn robust_ln_is_the_mixture() {
        let (eps, lf) = (0.05, -2.0f64);
        for lp in [-100.0, -3.0, 0.0, 2.0] {
            let want = (eps * lf.exp() + (1.0 - eps) * f64::exp(lp)).ln();
            assert!((robust_ln(lp, eps, lf) - want).abs() < 1e-12);
        }
    }
}
