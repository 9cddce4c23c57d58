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
//!   angle refined by Newton's method).
//! * **Velocity** (eq. 8): `c_n = a . V`, `a = [n; c x n]`, is
//!   `N(0, sigma_v^2)` at a contact, with `sigma_v` a fraction of the
//!   link's largest point speed plus a floor.
//!
//! Each density is mixed with an outlier density of weight `eps`, so one
//! bad step costs a bounded amount.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::spatial::Twist;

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
    /// residual, except that a fit whose unconstrained optimum leaves the
    /// cone and already has a residual past `TORQUE_CUT` (where the
    /// likelihood is at its floor whatever the force) returns that residual
    /// and no force. The force is in the link frame (N).
    pub(super) fn fit(&self, c: &Vector3<f64>, n: &Vector3<f64>, mu: f64) -> (f64, Vector3<f64>) {
        self.fit_within(c, n, mu, TORQUE_CUT)
    }

    /// The best force at `(c, n)` in the cone of `mu` and its squared
    /// residual, however poor the fit (the forces that are reported, and
    /// the joint fit of several contacts, need the force itself).
    pub(super) fn fit_exact(
        &self,
        c: &Vector3<f64>,
        n: &Vector3<f64>,
        mu: f64,
    ) -> (f64, Vector3<f64>) {
        self.fit_within(c, n, mu, f64::INFINITY)
    }

    #[inline(always)]
    fn fit_within(
        &self,
        c: &Vector3<f64>,
        n: &Vector3<f64>,
        mu: f64,
        cut: f64,
    ) -> (f64, Vector3<f64>) {
        let sv = Vector3::new(self.s[0], self.s[1], self.s[2]);
        let sw = Vector3::new(self.s[3], self.s[4], self.s[5]);
        let b = sv - c.cross(&sw);
        let p = self.point_block(c);
        let resid = |f: &Vector3<f64>| self.t2 - 2.0 * f.dot(&b) + f.dot(&(p * f));
        let f0 = solve_spd(&p, &b);
        if in_cone(&f0, n, mu) {
            return (resid(&f0).max(0.0), f0);
        }
        let r0 = resid(&f0);
        if r0 > cut {
            // Far outside the fit either way: the floor of the likelihood.
            return (r0.max(0.0), Vector3::zeros());
        }
        // The optimum is on the cone's surface (or at its apex): along a
        // generator g(th) = -n + mu (cos th t1 + sin th t2), the best
        // magnitude is (b . g)^+ / (g^T P g), leaving t2 - ((b . g)^+)^2 /
        // (g^T P g). Both are quadratics in (1, cos th, sin th), whose
        // coefficients are taken once; a scan of the angle, then Newton's
        // method on the gain from the scan's best, each step's cosine and
        // sine by series and angle addition (no trigonometric call).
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
        let (mut best_i, mut best) = (0, f64::NEG_INFINITY);
        for (i, &cs) in SCAN.iter().enumerate() {
            let v = gain(cs);
            if v > best {
                best = v;
                best_i = i;
            }
        }
        if best <= 0.0 {
            // No generator pushes along the torques' force: the apex.
            return (self.t2.max(0.0), Vector3::zeros());
        }
        // The gain N^2 / D, N = mu (b1 c + b2 s) - bn, D = g^T P g, and its
        // first two derivatives in the angle (c' = -s, s' = c).
        let newton = |(co, si): (f64, f64)| {
            let nv = mu * (b1 * co + b2 * si) - bn;
            let n1v = mu * (b2 * co - b1 * si);
            let n2v = -(nv + bn);
            let (cc, ss, cs) = (co * co, si * si, co * si);
            let dv = nn - 2.0 * mu * (co * n1 + si * n2)
                + mu * mu * (cc * q11 + 2.0 * cs * q12 + ss * q22);
            let d1 = 2.0 * mu * (si * n1 - co * n2)
                + mu * mu * (2.0 * cs * (q22 - q11) + 2.0 * (cc - ss) * q12);
            let d2 = 2.0 * mu * (co * n1 + si * n2)
                + mu * mu * (2.0 * (cc - ss) * (q22 - q11) - 8.0 * cs * q12);
            let g1 = 2.0 * nv * n1v / dv - nv * nv * d1 / (dv * dv);
            let g2 = 2.0 * (n1v * n1v + nv * n2v) / dv
                - 4.0 * nv * n1v * d1 / (dv * dv)
                - nv * nv * d2 / (dv * dv)
                + 2.0 * nv * nv * d1 * d1 / (dv * dv * dv);
            (g1, g2)
        };
        let rot =
            |(c0, s0): (f64, f64), (ca, sa): (f64, f64)| (c0 * ca - s0 * sa, s0 * ca + c0 * sa);
        let (mut cs, mut v) = (SCAN[best_i], best);
        // Steps stay within the scan's bracket: its best is at most half
        // its spacing (15 degrees) from the optimum.
        let mut travelled = 0.0f64;
        for _ in 0..NEWTON_STEPS {
            let (g1, g2) = newton(cs);
            // Uphill by Newton where the gain is concave, else a bounded
            // step along its slope.
            let mut step = if g2 < 0.0 {
                -g1 / g2
            } else {
                g1.signum() * MAX_STEP
            };
            step = step.clamp(-MAX_STEP, MAX_STEP);
            step = step.clamp(-BRACKET - travelled, BRACKET - travelled);
            if step.abs() < ANGLE_TOL {
                // Converged: a step this small changes the gain below
                // rounding, so trying it would only cost the backtracking.
                break;
            }
            let mut moved = false;
            for _ in 0..4 {
                let next = rot(cs, cos_sin_small(step));
                let vn = gain(next);
                if vn > v {
                    (cs, v, moved) = (next, vn, true);
                    travelled += step;
                    break;
                }
                step *= 0.5;
            }
            if !moved || step.abs() < ANGLE_TOL {
                break;
            }
        }
        // Renormalize the accumulated rotation's rounding.
        let r = (cs.0 * cs.0 + cs.1 * cs.1).sqrt();
        let cs = (cs.0 / r, cs.1 / r);
        // The scan's best only ever improved: v >= best.
        let v = v.max(gain(cs));
        ((self.t2 - v).max(0.0), force(cs))
    }

    /// `P = E G E^T` with `E = [I, -C]`, `C = hat(c)`: with `G`'s blocks
    /// `[A, B; B^T, D]`, `P = A + M + M^T + S`, where row `r` of `M = B C`
    /// is `B_r x c` and `S_ij = (e_i x c)^T D (e_j x c)` (symmetric), term
    /// by term so the zeros of `C` cost nothing.
    #[inline]
    fn point_block(&self, c: &Vector3<f64>) -> Matrix3<f64> {
        let g = &self.g;
        let (cx, cy, cz) = (c.x, c.y, c.z);
        let mut m = Matrix3::zeros();
        for r in 0..3 {
            let (b0, b1, b2) = (g[(r, 3)], g[(r, 4)], g[(r, 5)]);
            m[(r, 0)] = b1 * cz - b2 * cy;
            m[(r, 1)] = b2 * cx - b0 * cz;
            m[(r, 2)] = b0 * cy - b1 * cx;
        }
        // D u_j for u_0 = (0, -cz, cy), u_1 = (cz, 0, -cx), u_2 = (-cy, cx, 0).
        let d = |i: usize, j: usize| g[(3 + i, 3 + j)];
        let du0 = Vector3::new(
            -d(0, 1) * cz + d(0, 2) * cy,
            -d(1, 1) * cz + d(1, 2) * cy,
            -d(2, 1) * cz + d(2, 2) * cy,
        );
        let du1 = Vector3::new(
            d(0, 0) * cz - d(0, 2) * cx,
            d(1, 0) * cz - d(1, 2) * cx,
            d(2, 0) * cz - d(2, 2) * cx,
        );
        let du2 = Vector3::new(
            -d(0, 0) * cy + d(0, 1) * cx,
            -d(1, 0) * cy + d(1, 1) * cx,
            -d(2, 0) * cy + d(2, 1) * cx,
        );
        let s00 = -cz * du0.y + cy * du0.z;
        let s11 = cz * du1.x - cx * du1.z;
        let s22 = -cy * du2.x + cx * du2.y;
        let s01 = -cz * du1.y + cy * du1.z;
        let s02 = -cz * du2.y + cy * du2.z;
        let s12 = cz * du2.x - cx * du2.z;
        let s = Matrix3::new(s00, s01, s02, s01, s11, s12, s02, s12, s22);
        g.fixed_view::<3, 3>(0, 0) + m + m.transpose() + s
    }
}

/// `P^-1 b` for a symmetric positive semi-definite `P`, regularized by
/// `1e-9 tr(P)` on the diagonal, by `L D L^T` (no square roots); zero when
/// `P` vanishes or a pivot is not positive (no force is determined).
#[inline]
fn solve_spd(p: &Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let tr = p.trace();
    if tr.is_nan() || tr <= 1e-300 {
        return Vector3::zeros();
    }
    let reg = 1e-9 * tr;
    let (d0, p11, p22) = (p[(0, 0)] + reg, p[(1, 1)] + reg, p[(2, 2)] + reg);
    let (p10, p20, p21) = (p[(1, 0)], p[(2, 0)], p[(2, 1)]);
    if d0 <= 0.0 {
        return Vector3::zeros();
    }
    let (l10, l20) = (p10 / d0, p20 / d0);
    let d1 = p11 - l10 * p10;
    if d1 <= 0.0 {
        return Vector3::zeros();
    }
    let l21 = (p21 - l20 * p10) / d1;
    let d2 = p22 - l20 * p20 - l21 * l21 * d1;
    if d2 <= 0.0 {
        return Vector3::zeros();
    }
    let y1 = b.y - l10 * b.x;
    let y2 = b.z - l20 * b.x - l21 * y1;
    let x2 = y2 / d2;
    let x1 = y1 / d1 - l21 * x2;
    let x0 = b.x / d0 - l10 * x1 - l20 * x2;
    Vector3::new(x0, x1, x2)
}

/// Newton steps of the cone fit after the scan: quadratic convergence
/// from within 15 degrees leaves the angle at rounding after four or five.
const NEWTON_STEPS: usize = 6;

/// The refinement stops at a step below this (rad): the gain's change is
/// then of order its curvature times `1e-16`, below rounding.
const ANGLE_TOL: f64 = 1e-8;

/// The longest Newton step (rad), half the scan's spacing.
const MAX_STEP: f64 = std::f64::consts::PI / 12.0;

/// How far (rad) the refinement may move from the scan's best: its
/// spacing, the scan's neighbours of it.
const BRACKET: f64 = std::f64::consts::PI / 6.0;

/// `(cos x, sin x)` for `|x| <= pi / 12` by their Taylor series to the
/// ninth order (error below 1e-12 there).
#[inline]
fn cos_sin_small(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let c = 1.0 - x2 / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0)));
    let s = x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0))));
    (c, s)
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

/// Whether `f` pushes into the surface of outward normal `n` within the
/// friction cone of `mu`.
fn in_cone(f: &Vector3<f64>, n: &Vector3<f64>, mu: f64) -> bool {
    let fnorm = -f.dot(n);
    fnorm >= 0.0 && (f + n * fnorm).norm() <= mu * fnorm
}

/// A density `p` mixed with the outlier density `floor` of weight `eps`,
/// in logs: `ln(eps floor + (1 - eps) p)` from `ln p` without underflow,
/// with the logarithms of `eps` and `1 - eps` taken once for the
/// per-sample loop.
#[derive(Clone, Copy, Debug)]
pub(super) struct Mixture {
    /// `ln(eps) + ln(floor)`.
    ln_outlier: f64,
    /// `ln(1 - eps)`.
    ln_keep: f64,
}

impl Mixture {
    pub(super) fn new(eps: f64, ln_floor: f64) -> Self {
        Self {
            ln_outlier: eps.ln() + ln_floor,
            ln_keep: (1.0 - eps).ln(),
        }
    }

    /// The mixture's lowest log-density, `ln(eps floor)`: its limit as
    /// `p -> 0`, what a hypothesis that is not scored is given.
    #[inline]
    pub(super) fn floor(&self) -> f64 {
        self.ln_outlier
    }

    /// `ln(eps floor + (1 - eps) p)` from `ln p`.
    #[inline]
    pub(super) fn ln(&self, ln_p: f64) -> f64 {
        let (a, b) = (self.ln_outlier, self.ln_keep + ln_p);
        let (hi, lo) = if a > b { (a, b) } else { (b, a) };
        let d = lo - hi;
        // Below e^-40 the smaller term is under half an ulp of any sum
        // whose magnitude is over 1e-2: skip its exp and log.
        if d < -40.0 { hi } else { hi + d.exp().ln_1p() }
    }

    /// The least `ln p` whose mixture reaches `y`: `-inf` when every `p`
    /// does (`y` at or below the floor), so that `ln(..) < y` is `ln p <
    /// inverse(y)`, tested without an exponential or a logarithm.
    pub(super) fn inverse(&self, y: f64) -> f64 {
        if y <= self.ln_outlier {
            f64::NEG_INFINITY
        } else {
            // ln(e^y - e^a) - ln(1 - eps), with a = ln(eps floor).
            y + (-(self.ln_outlier - y).exp()).ln_1p() - self.ln_keep
        }
    }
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

/// One link's constants for scoring its samples at one step, and the
/// bounds of any sample's step log-likelihood there.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct LinkEvidence {
    /// The link's body twist `[v; w]` now, and before the impact (eq. 9).
    pub twist: Twist,
    pub before: Twist,
    /// `c_n`'s standard deviation now and before the impact (m/s).
    pub sig_v: f64,
    pub sig_b: f64,
    /// `ln` of the velocity density at `c_n = 0` over the outlier's:
    /// `-ln(sig_v sqrt(2 pi)) + ln(range)`.
    pub ln_peak: f64,
    /// The share of every sample: the support's term, and the torque's at
    /// the wrench floor when the link's samples are not fitted one by one.
    pub shared: f64,
    /// Whether each sample's force is fitted (`torque`), whether `c_n` is
    /// scored (`velocity`).
    pub torque: bool,
    pub velocity: bool,
    /// The torque term's upper bound: its value at the wrench floor.
    pub torque_max: f64,
}

impl LinkEvidence {
    /// The step log-likelihood of the sample at `c` with outward normal
    /// `n` (link frame), without the approach's term.
    #[inline]
    pub(super) fn ll(
        &self,
        fit: &TorqueFit,
        mu: f64,
        mix: &Mixtures,
        c: &Vector3<f64>,
        n: &Vector3<f64>,
    ) -> f64 {
        let mut ll = self.shared;
        if self.torque {
            let (r2, _) = fit.fit(c, n, mu);
            ll += mix.torque.ln(-0.5 * r2);
        }
        if self.velocity {
            ll += self.velocity_ll(mix, c, n);
        }
        ll
    }

    /// The velocity term (eq. 8): `c_n = n . (v + w x c)` against
    /// `N(0, sig_v^2)`, mixed with the outlier.
    #[inline]
    pub(super) fn velocity_ll(&self, mix: &Mixtures, c: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        mix.velocity.ln(self.ln_peak - 0.5 * self.z2(c, n))
    }

    /// `z^2 = (c_n / sig_v)^2` of the sample at `(c, n)`.
    #[inline]
    pub(super) fn z2(&self, c: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        let z = n.dot(&self.twist.point_velocity(c)) / self.sig_v;
        z * z
    }

    /// The largest [`LinkEvidence::z2`] at which a sample's
    /// [`LinkEvidence::ll`] may reach `y`, its torque term at its bound:
    /// past it, the torque fit cannot matter. Infinite when `c_n` is not
    /// scored or any `z` may reach it.
    pub(super) fn z2_limit(&self, mix: &Mixtures, y: f64) -> f64 {
        if !self.velocity {
            return f64::INFINITY;
        }
        let rest = y - self.with_terms(self.torque_max, 0.0);
        // ln_peak - z^2 / 2 >= inverse(rest), with a margin for rounding
        // (the bound only skips work, the exact test follows).
        let x = mix.velocity.inverse(rest);
        2.0 * (self.ln_peak - x) + 1e-9
    }

    /// An upper bound of [`LinkEvidence::ll`] over the link.
    pub(super) fn ll_max(&self, mix: &Mixtures) -> f64 {
        self.with_terms(self.torque_max, mix.velocity.ln(self.ln_peak))
    }

    /// The lowest [`LinkEvidence::ll`] can be: what a sample that is not
    /// scored is given.
    pub(super) fn ll_floor(&self, mix: &Mixtures) -> f64 {
        self.with_terms(mix.torque.floor(), mix.velocity.floor())
    }

    /// The shared term plus the given torque and velocity terms, each
    /// where it is scored.
    #[inline]
    fn with_terms(&self, torque: f64, velocity: f64) -> f64 {
        let mut ll = self.shared;
        if self.torque {
            ll += torque;
        }
        if self.velocity {
            ll += velocity;
        }
        ll
    }

    /// Eq. 9's term: the point was moving into the obstacle before the
    /// impact.
    #[inline]
    pub(super) fn approach_ll(&self, mix: &Mixtures, c: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        let cb = n.dot(&self.before.point_velocity(c));
        mix.velocity.ln(ln_normal_cdf(cb / self.sig_b))
    }
}

/// The step's two outlier mixtures.
#[derive(Clone, Copy, Debug)]
pub(super) struct Mixtures {
    pub torque: Mixture,
    pub velocity: Mixture,
}

/// At most this many passes of [`fit_jointly`]'s descent, which stops
/// earlier when no force moves by more than [`JOINT_TOLERANCE`] of the
/// largest.
const JOINT_PASSES: usize = 200;

/// [`fit_jointly`]'s relative tolerance.
const JOINT_TOLERANCE: f64 = 1e-9;

/// The forces of `m` contacts at once (into `forces`, link frames, N):
/// the minimum of the whitened `|tau - sum_i J_ci^T f_i|^2` with each
/// `f_i` in its friction cone, a convex problem. First the unconstrained
/// least squares of all `3 m` components (normal equations, `L D L^T`, a
/// ridge of `1e-9` of the trace for contacts that are more unknowns than
/// joints): the answer when every force lies in its cone. Else block
/// coordinate descent from there, each force projected into its cone
/// first: each force is the cone fit ([`TorqueFit::fit_exact`]) against
/// the torque the others leave, in turn, which converges to the optimum.
/// One contact is the single fit. Per contact `i` and joint `j`:
/// `cols[i * nv + j]` its whitened point-force column (`E J_j / sigma_j`),
/// `bcols[i * nv + j]` its link's whitened wrench column (`J_j /
/// sigma_j`); `gram[i]` the link's `G`, `contact[i]` the point and outward
/// normal; `tw` the whitened torque; `normal` scratch of at least `(3
/// m)^2`.
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_jointly(
    nv: usize,
    tw: &[f64],
    cols: &[Vector3<f64>],
    bcols: &[Vector6<f64>],
    gram: &[Matrix6<f64>],
    contact: &[(Vector3<f64>, Vector3<f64>)],
    mu: f64,
    forces: &mut [Vector3<f64>],
    normal: &mut [f64],
) {
    let m = forces.len();
    let single = |i: usize, forces: &[Vector3<f64>]| {
        let (mut sv, mut t2) = (Vector6::zeros(), 0.0);
        for j in 0..nv {
            let mut r = tw[j];
            for l in (0..m).filter(|&l| l != i) {
                r -= cols[l * nv + j].dot(&forces[l]);
            }
            t2 += r * r;
            sv += bcols[i * nv + j] * r;
        }
        let fit = TorqueFit {
            s: sv,
            g: gram[i],
            t2,
        };
        let (c, n) = contact[i];
        fit.fit_exact(&c, &n, mu).1
    };
    if m == 1 {
        forces[0] = single(0, forces);
        return;
    }
    // The unconstrained optimum: (A^T A + ridge) x = A^T tw, A the nv x 3m
    // point-force columns.
    let d = 3 * m;
    if m > MAX_JOINT || normal.len() < d * d {
        forces.fill(Vector3::zeros());
    } else {
        let a = &mut normal[..d * d];
        let mut x = [0.0f64; 3 * MAX_JOINT];
        let x = &mut x[..d];
        let col = |r: usize, j: usize| cols[(r / 3) * nv + j][r % 3];
        let mut trace = 0.0;
        for r in 0..d {
            for c in 0..=r {
                let v: f64 = (0..nv).map(|j| col(r, j) * col(c, j)).sum();
                a[r * d + c] = v;
                a[c * d + r] = v;
            }
            trace += a[r * d + r];
            x[r] = (0..nv).map(|j| col(r, j) * tw[j]).sum();
        }
        let ridge = 1e-9 * trace.max(1e-300);
        for r in 0..d {
            a[r * d + r] += ridge;
        }
        solve_ldlt_in_place(a, d, x);
        let mut inside = true;
        for (i, f) in forces.iter_mut().enumerate() {
            *f = Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
            inside &= in_cone(f, &contact[i].1, mu);
        }
        if inside {
            return;
        }
        for (i, f) in forces.iter_mut().enumerate() {
            *f = project_to_cone(f, &contact[i].1, mu);
        }
    }
    for _ in 0..JOINT_PASSES {
        let (mut change, mut size): (f64, f64) = (0.0, 0.0);
        for i in 0..m {
            let f = single(i, forces);
            change = change.max((f - forces[i]).norm());
            size = size.max(f.norm());
            forces[i] = f;
        }
        if change <= JOINT_TOLERANCE * size {
            break;
        }
    }
}

/// Contacts beyond this many are fitted by the descent from zero forces
/// alone (the unconstrained start is solved on the stack).
pub(super) const MAX_JOINT: usize = 16;

/// Solves `A x = b` in place for a symmetric positive definite `A` (`d x
/// d`, row-major, overwritten by its `L D L^T` factors): `b` becomes `x`.
fn solve_ldlt_in_place(a: &mut [f64], d: usize, b: &mut [f64]) {
    for j in 0..d {
        let mut djj = a[j * d + j];
        for k in 0..j {
            djj -= a[j * d + k] * a[j * d + k] * a[k * d + k];
        }
        let djj = if djj.abs() > 1e-300 { djj } else { 1e-300 };
        a[j * d + j] = djj;
        for i in j + 1..d {
            let mut v = a[i * d + j];
            for k in 0..j {
                v -= a[i * d + k] * a[j * d + k] * a[k * d + k];
            }
            a[i * d + j] = v / djj;
        }
    }
    for i in 0..d {
        for k in 0..i {
            b[i] -= a[i * d + k] * b[k];
        }
    }
    for i in 0..d {
        b[i] /= a[i * d + i];
    }
    for i in (0..d).rev() {
        for k in i + 1..d {
            b[i] -= a[k * d + i] * b[k];
        }
    }
}

/// The nearest point of the friction cone `{f : -f . n >= |f_t| / mu}` to
/// `f` (Euclidean projection onto a second-order cone).
fn project_to_cone(f: &Vector3<f64>, n: &Vector3<f64>, mu: f64) -> Vector3<f64> {
    let fn_ = -f.dot(n);
    let ft = f + n * fn_;
    let t = ft.norm();
    if t <= mu * fn_ {
        return *f;
    }
    if mu * t <= -fn_ {
        return Vector3::zeros();
    }
    // Onto the surface: the normal part a and tangential part mu a with
    // a = (fn + mu t) / (1 + mu^2).
    let a = (fn_ + mu * t) / (1.0 + mu * mu);
    -n * a + ft * (mu * a / t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::hat;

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

    /// The point Jacobian `E J` (3 x 7), `E = [I, -hat(c)]`, the fit's
    /// definition written out densely.
    fn point_jacobian(j: &nalgebra::DMatrix<f64>, c: &Vector3<f64>) -> nalgebra::DMatrix<f64> {
        let mut e = nalgebra::DMatrix::<f64>::zeros(3, 6);
        e.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
        e.view_mut((0, 3), (3, 3)).copy_from(&(-hat(c)));
        &e * j
    }

    /// `|tau - J_c^T f|^2`, densely.
    fn residual(
        jc: &nalgebra::DMatrix<f64>,
        tau: &nalgebra::DVector<f64>,
        f: &Vector3<f64>,
    ) -> f64 {
        (tau - jc.transpose() * nalgebra::DVector::from_column_slice(f.as_slice())).norm_squared()
    }

    #[test]
    fn exact_force_in_the_cone_is_recovered() {
        // A random 6 x 7 Jacobian; the force pushes into n within the cone.
        let j = jacobian();
        let c = Vector3::new(0.05, -0.02, 0.1);
        let n = Vector3::new(0.0, 1.0, 0.0);
        let f = Vector3::new(0.3, -2.0, 0.4);
        let jc = point_jacobian(&j, &c);
        let tau = jc.transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
        let fit = fit_for(&j, &tau);
        let (r2, got) = fit.fit(&c, &n, 0.5);
        assert!(r2 < 1e-8 * fit.t2, "{r2}");
        assert!((got - f).norm() < 1e-6, "{got}");
    }

    /// The inputs of [`fit_jointly`] for contacts `(J, c, n)`, and the
    /// dense point Jacobians.
    #[allow(clippy::type_complexity)]
    fn joint_inputs(
        contacts: &[(nalgebra::DMatrix<f64>, Vector3<f64>, Vector3<f64>)],
    ) -> (
        Vec<Vector3<f64>>,
        Vec<Vector6<f64>>,
        Vec<Matrix6<f64>>,
        Vec<(Vector3<f64>, Vector3<f64>)>,
        Vec<nalgebra::DMatrix<f64>>,
    ) {
        let (mut cols, mut bcols, mut gram, mut pn, mut jcs) =
            (vec![], vec![], vec![], vec![], vec![]);
        for (j, c, n) in contacts {
            let jc = point_jacobian(j, c);
            for col in 0..7 {
                cols.push(Vector3::new(jc[(0, col)], jc[(1, col)], jc[(2, col)]));
                bcols.push(Vector6::from_iterator(j.column(col).iter().copied()));
            }
            let g6 = j * j.transpose();
            gram.push(Matrix6::from_iterator(g6.iter().copied()));
            pn.push((*c, *n));
            jcs.push(jc);
        }
        (cols, bcols, gram, pn, jcs)
    }

    /// A second full-rank 6 x 7 matrix, other than [`jacobian`]'s.
    fn jacobian2() -> nalgebra::DMatrix<f64> {
        let j = jacobian();
        nalgebra::DMatrix::from_fn(6, 7, |r, c| {
            j[((r + 2) % 6, (c + 3) % 7)] * if (r + c) % 2 == 0 { 1.0 } else { -0.7 }
        })
    }

    /// Two contacts (on [`jacobian`]'s and [`jacobian2`]'s links) with
    /// forces `truth`, their torque, and [`fit_jointly`]'s forces for it.
    struct TwoContacts {
        contacts: [(nalgebra::DMatrix<f64>, Vector3<f64>, Vector3<f64>); 2],
        cols: Vec<Vector3<f64>>,
        bcols: Vec<Vector6<f64>>,
        gram: Vec<Matrix6<f64>>,
        pn: Vec<(Vector3<f64>, Vector3<f64>)>,
        jcs: Vec<nalgebra::DMatrix<f64>>,
        tau: nalgebra::DVector<f64>,
        got: [Vector3<f64>; 2],
    }

    fn two_contacts(truth: &[Vector3<f64>; 2]) -> TwoContacts {
        let contacts = [
            (
                jacobian(),
                Vector3::new(0.05, -0.02, 0.1),
                Vector3::new(0.0, 1.0, 0.0),
            ),
            (
                jacobian2(),
                Vector3::new(-0.03, 0.04, 0.02),
                Vector3::new(0.0, 0.0, -1.0),
            ),
        ];
        let (cols, bcols, gram, pn, jcs) = joint_inputs(&contacts);
        let mut tau = nalgebra::DVector::zeros(7);
        for (jc, f) in jcs.iter().zip(truth) {
            tau += jc.transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
        }
        let mut got = [Vector3::zeros(); 2];
        fit_jointly(
            7,
            tau.as_slice(),
            &cols,
            &bcols,
            &gram,
            &pn,
            0.5,
            &mut got,
            &mut [0.0; 36],
        );
        TwoContacts {
            contacts,
            cols,
            bcols,
            gram,
            pn,
            jcs,
            tau,
            got,
        }
    }

    #[test]
    fn two_forces_in_their_cones_are_recovered_jointly() {
        let truth = [Vector3::new(0.3, -2.0, 0.4), Vector3::new(-0.5, 0.2, 3.0)];
        let TwoContacts {
            contacts,
            cols,
            bcols,
            gram,
            pn,
            tau,
            got,
            ..
        } = two_contacts(&truth);
        for (g, f) in got.iter().zip(&truth) {
            assert!((g - f).norm() < 1e-4 * f.norm(), "{g} against {f}");
        }
        // One contact alone is the single fit.
        let mut one = [Vector3::zeros()];
        fit_jointly(
            7,
            tau.as_slice(),
            &cols[..7],
            &bcols[..7],
            &gram[..1],
            &pn[..1],
            0.5,
            &mut one,
            &mut [0.0; 9],
        );
        let single = fit_for(&contacts[0].0, &tau)
            .fit_exact(&pn[0].0, &pn[0].1, 0.5)
            .1;
        assert!((one[0] - single).norm() < 1e-12 * (1.0 + single.norm()));
    }

    #[test]
    fn the_joint_fit_keeps_each_force_in_its_cone_and_beats_each_alone() {
        // The second contact's true force pulls: no pushing pair explains
        // the torque, and the joint optimum sits on the cones.
        let truth = [Vector3::new(0.3, -2.0, 0.4), Vector3::new(-0.5, 0.2, -3.0)];
        let TwoContacts {
            contacts,
            pn,
            jcs,
            tau,
            got,
            ..
        } = two_contacts(&truth);
        let joint = {
            let mut r = tau.clone();
            for (jc, f) in jcs.iter().zip(&got) {
                r -= jc.transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
            }
            r.norm_squared()
        };
        for (i, (f, (_, n))) in got.iter().zip(&pn).enumerate() {
            // In the cone, to rounding.
            let fn_ = -f.dot(n);
            let ft = (f - n * f.dot(n)).norm();
            assert!(fn_ >= -1e-9 && ft <= 0.5 * fn_ + 1e-6, "force {i}: {f}");
            let alone = fit_for(&contacts[i].0, &tau)
                .fit_exact(&pn[i].0, &pn[i].1, 0.5)
                .0;
            assert!(
                joint <= alone + 1e-9,
                "joint {joint} against contact {i} alone {alone}"
            );
        }
        // A fixed point: each force is the best in its cone given the other.
        for i in 0..2 {
            let mut rest = tau.clone();
            let o = 1 - i;
            rest -= jcs[o].transpose() * nalgebra::DVector::from_column_slice(got[o].as_slice());
            let best = fit_for(&contacts[i].0, &rest)
                .fit_exact(&pn[i].0, &pn[i].1, 0.5)
                .1;
            assert!(
                (best - got[i]).norm() < 1e-4 * (1.0 + best.norm()),
                "{best} against {}",
                got[i]
            );
        }
    }

    #[test]
    fn a_pulling_force_is_not_explained() {
        let j = jacobian();
        let c = Vector3::new(0.05, -0.02, 0.1);
        let n = Vector3::new(0.0, 1.0, 0.0);
        let f = Vector3::new(0.0, 2.0, 0.0); // pulls: outside the cone
        let tau =
            point_jacobian(&j, &c).transpose() * nalgebra::DVector::from_column_slice(f.as_slice());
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
        let jc = point_jacobian(&j, &c);
        let resid = |g: &Vector3<f64>| residual(&jc, &tau, g);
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
    fn the_refinement_finds_the_best_generator() {
        // Random torques, points and normals: the fit is at least as good
        // as the best of 7,200 generator angles with their best magnitude
        // (the refinement's optimum is a true one, not the scan's), and
        // never better than the exact residual of the force it returns.
        let j = jacobian();
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        for _ in 0..300 {
            let tau = nalgebra::DVector::from_fn(7, |_, _| rnd());
            let fit = fit_for(&j, &tau);
            let c = Vector3::new(rnd(), rnd(), rnd()) * 0.1;
            let n = Vector3::new(rnd(), rnd(), rnd()).normalize();
            let mu = 0.2 + 0.4 * (rnd() + 1.0);
            let (r2, f) = fit.fit(&c, &n, mu);
            assert!(in_cone(&f, &n, mu + 1e-9) || f.norm() < 1e-12);
            let jc = point_jacobian(&j, &c);
            let resid = |g: &Vector3<f64>| residual(&jc, &tau, g);
            assert!((resid(&f) - r2).abs() < 1e-9 * (1.0 + r2));
            let (t1, t2) = crate::spatial::tangent_basis(&n);
            let p = &jc * jc.transpose();
            let b = &jc * &tau;
            let mut dense = tau.norm_squared();
            for a in 0..7200 {
                let th = a as f64 * std::f64::consts::TAU / 7200.0;
                let g = -n + (t1 * th.cos() + t2 * th.sin()) * mu;
                let gv = nalgebra::DVector::from_column_slice(g.as_slice());
                let bg = gv.dot(&b).max(0.0);
                let gpg = gv.dot(&(&p * &gv));
                if gpg > 0.0 {
                    dense = dense.min(resid(&(g * (bg / gpg))));
                }
            }
            assert!(r2 <= dense + 1e-9 * (1.0 + dense), "{r2} > {dense}");
        }
    }

    #[test]
    fn the_point_block_and_its_solve_are_their_definitions() {
        let j = jacobian();
        let fit = fit_for(&j, &nalgebra::DVector::zeros(7));
        for k in 0..50 {
            let a = k as f64 * 0.37;
            let c = Vector3::new(0.2 * a.cos(), -0.1 * a.sin(), 0.05 * (k as f64 - 25.0));
            let jc = point_jacobian(&j, &c);
            let dense = &jc * jc.transpose();
            let p = fit.point_block(&c);
            for (x, y) in p.iter().zip(dense.iter()) {
                assert!((x - y).abs() < 1e-12 * (1.0 + y.abs()), "{p} {dense}");
            }
            let b = Vector3::new(a.sin(), 1.0, -a.cos());
            let want = p.cholesky().unwrap().solve(&b);
            let got = solve_spd(&p, &b);
            assert!((got - want).norm() < 1e-6 * want.norm(), "{got} {want}");
        }
        // Singular: no force is determined.
        assert_eq!(
            solve_spd(&Matrix3::zeros(), &Vector3::x()),
            Vector3::zeros()
        );
    }

    #[test]
    fn normal_cdf_matches_known_values() {
        assert!((ln_normal_cdf(0.0) - 0.5f64.ln()).abs() < 1e-6);
        assert!((ln_normal_cdf(1.0) - 0.841_344_746f64.ln()).abs() < 1e-6);
        assert!((ln_normal_cdf(-3.0) - 0.001_349_898f64.ln()).abs() < 1e-5);
        assert!((ln_normal_cdf(-6.0) - (9.865_876e-10f64).ln()).abs() < 0.05);
    }

    #[test]
    fn the_mixture_is_its_definition() {
        let (eps, lf) = (0.05, -2.0f64);
        for lp in [-100.0, -3.0, 0.0, 2.0] {
            let want = (eps * lf.exp() + (1.0 - eps) * f64::exp(lp)).ln();
            assert!((Mixture::new(eps, lf).ln(lp) - want).abs() < 1e-12);
        }
    }

    #[test]
    fn the_mixture_inverse_undoes_it() {
        let m = Mixture::new(0.05, -12.5);
        for lp in [-30.0, -10.0, -3.0, 0.0, 1.5] {
            let y = m.ln(lp);
            assert!((m.inverse(y) - lp).abs() < 1e-9 * (1.0 + lp.abs()), "{lp}");
        }
        // At or below the floor every density reaches it.
        assert_eq!(m.inverse(m.floor()), f64::NEG_INFINITY);
        assert_eq!(m.inverse(m.floor() - 1.0), f64::NEG_INFINITY);
    }

    #[test]
    fn past_the_velocity_limit_no_sample_reaches_the_level() {
        // A link turning about z with a lateral velocity, with and without
        // a torque bound: every sample whose z^2 is past the limit for a
        // level is below it whatever its torque fit.
        let mix = Mixtures {
            torque: Mixture::new(0.05, -12.5),
            velocity: Mixture::new(0.05, 0.0),
        };
        for torque in [false, true] {
            let ev = LinkEvidence {
                twist: Twist::new(Vector3::new(0.1, 0.0, 0.02), Vector3::new(0.0, 0.0, 0.8)),
                sig_v: 0.004,
                sig_b: 0.004,
                ln_peak: 3.2,
                shared: -1.0,
                torque,
                velocity: true,
                torque_max: -0.3,
                ..Default::default()
            };
            for y in [-30.0, -5.0, -1.5, 0.5, 5.0] {
                let limit = ev.z2_limit(&mix, y);
                for k in 0..200 {
                    let a = k as f64 * 0.1;
                    let c = Vector3::new(0.1 * a.cos(), 0.1 * a.sin(), 0.01 * k as f64);
                    let n = Vector3::new(a.cos(), a.sin(), 0.0);
                    // The bound: the torque term at its largest.
                    let mut ll = ev.shared + ev.velocity_ll(&mix, &c, &n);
                    if torque {
                        ll += ev.torque_max;
                    }
                    if ev.z2(&c, &n) > limit {
                        assert!(ll < y, "{torque} {y} {k}: {ll}");
                    } else {
                        assert!(ll >= y - 1e-6, "{torque} {y} {k}: {ll}");
                    }
                }
            }
        }
    }
}
