//! A hypothesis of the tracker: a contact point on the link surface with
//! its velocity over the surface and its evidence, its prediction and
//! update (a constant-velocity filter), and the densities its score sums.

use nalgebra::Vector3;

use crate::localize::cluster::UnionFind;

/// The most hypotheses kept at once.
pub(super) const MAX_TRACKS: usize = 32;

/// Hypotheses further than this (nats) below the best are dropped.
pub(super) const PRUNE: f64 = 60.0;

/// The floor of eq. 9's probability (a point that was not seen approaching
/// is unlikely, not impossible: velocities are noisy).
pub(super) const EQ9_FLOOR: f64 = 1e-4;

/// A hypothesis: a contact point moving on the link surface.
#[derive(Clone, Copy, Debug)]
pub(super) struct Track {
    pub(super) point: Vector3<f64>,
    pub(super) normal: Vector3<f64>,
    /// The cone of normals (equal for a face).
    pub(super) cone: [Vector3<f64>; 2],
    pub(super) is_cone: bool,
    /// Rate of the point over the surface (link frame, m/s).
    pub(super) velocity: Vector3<f64>,
    /// Accumulated log-likelihood ratio, with its prior.
    pub(super) score: f64,
    /// Born at the impact (eq. 9 applies) rather than after it.
    pub(super) at_impact: bool,
    /// Eq. 9's log-probability (0 when born after the impact).
    pub(super) eq9: f64,
    /// Whether it was matched to a zero-set cluster this step.
    pub(super) seen: bool,
    /// How long (s) it has gone unmatched.
    pub(super) unseen: f64,
    /// Variance (m^2) of its position, the covariance (m^2/s) of position
    /// and rate, and the variance (m^2/s^2) of its rate: a
    /// constant-velocity Kalman filter, the same along every axis.
    pub(super) var: f64,
    pub(super) cov_pv: f64,
    pub(super) var_v: f64,
}

impl Track {
    pub(super) fn total(&self) -> f64 {
        self.score + self.eq9
    }

    /// The direction that names its piece: a face's normal, or an edge's
    /// bisector (an edge's zero normal moves within its cone).
    pub(super) fn normal_key(&self) -> Vector3<f64> {
        key(self.is_cone, &self.normal, &self.cone)
    }
}

pub(super) fn key(is_cone: bool, normal: &Vector3<f64>, cone: &[Vector3<f64>; 2]) -> Vector3<f64> {
    if is_cone {
        (cone[0] + cone[1]).try_normalize(1e-12).unwrap_or(cone[0])
    } else {
        *normal
    }
}

impl Hypo {
    pub(super) fn normal_key(&self) -> Vector3<f64> {
        key(self.is_cone, &self.normal, &self.cone)
    }
}

/// Scratch of [`ContactTracker::gather`]: the zero set's points grouped
/// into parts.
#[derive(Clone, Debug, Default)]
pub(super) struct GroupScratch {
    pub(super) kind: Vec<(bool, u32, Vector3<f64>, Vector3<f64>)>,
    pub(super) uf: UnionFind,
    pub(super) order: Vec<u32>,
    pub(super) slot: Vec<u32>,
    pub(super) sums: Vec<PartSum>,
}

/// What the grouping sums over one zero-set part.
#[derive(Clone, Copy, Debug)]
pub(super) struct PartSum {
    /// Sum and count of its points (for a part without segments).
    pub(super) points: Vector3<f64>,
    pub(super) count: usize,
    /// Sum of its segments' midpoints weighted by their lengths, and the
    /// total length: the part's centroid as a curve, which its
    /// triangulation does not move.
    pub(super) mids: Vector3<f64>,
    pub(super) length: f64,
    /// The part's point nearest the centroid found so far: squared
    /// distance, the point, and the zero-set point it lies next to.
    pub(super) best: f64,
    pub(super) at: Vector3<f64>,
    pub(super) index: u32,
}

/// A zero-set part with the cone of the piece it lies on.
#[derive(Clone, Copy, Debug)]
pub(super) struct Hypo {
    pub(super) point: Vector3<f64>,
    pub(super) normal: Vector3<f64>,
    pub(super) cone: [Vector3<f64>; 2],
    pub(super) is_cone: bool,
}

/// The constant-velocity prediction of track `t` over `dt` with white
/// acceleration of standard deviation `acc` (m/s^2): its covariance grows;
/// its position is left where it was (the caller predicts from it).
pub(super) fn predict(t: &mut Track, dt: f64, acc: f64) {
    let q = acc * acc;
    t.var += 2.0 * dt * t.cov_pv + dt * dt * t.var_v + q * dt.powi(4) / 4.0;
    t.cov_pv += dt * t.var_v + q * dt.powi(3) / 2.0;
    t.var_v += q * dt * dt;
}

/// Moves track `t`, predicted at `pred`, towards hypothesis `h` whose
/// position has variance `mv`, by the Kalman gains of its position and
/// rate: a zero set that the step determines poorly (the link barely
/// turning) barely moves the track, and exact data move it onto the exact
/// zero set. The rate is kept within `vcap` (m/s): a contact migrates over
/// the link no faster than the link's points move (sliding) plus its
/// turning over the obstacle (rolling), so a zero set that sweeps faster is
/// not followed as a contact.
pub(super) fn absorb(t: &mut Track, h: &Hypo, pred: Vector3<f64>, mv: f64, vcap: f64) {
    let s = t.var + mv;
    let (kp, kv) = (t.var / s, t.cov_pv / s);
    let nu = h.point - pred;
    t.point = pred + nu * kp;
    t.velocity += nu * kv;
    let sp = t.velocity.norm();
    if sp > vcap {
        t.velocity *= vcap / sp;
    }
    let (p, c) = (t.var, t.cov_pv);
    t.var = (1.0 - kp) * p;
    t.cov_pv = (1.0 - kp) * c;
    t.var_v -= kv * c;
    t.normal = h.normal;
    t.cone = h.cone;
    t.is_cone = h.is_cone;
    t.seen = true;
    t.unseen = 0.0;
}

/// The standard normal CDF, to about 1e-7 (Numerical Recipes' `erfc`).
pub(super) fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * z);
    let erfc = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// `ln N(y; 0, s^2)`.
pub(super) fn ln_normal(y: f64, s: f64) -> f64 {
    -0.5 * (y / s).powi(2) - s.ln() - 0.918_938_533_204_672_7
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_matches_known_values() {
        for (x, want) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746_068_542_9),
            (-1.96, 0.024_997_895_148_220_43),
            (3.0, 0.998_650_101_968_369_9),
        ] {
            assert!((normal_cdf(x) - want).abs() < 2e-7, "{x}");
        }
    }
}
