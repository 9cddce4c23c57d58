//! The position-based method (Sec. III-A): the link surface at `t - dt`
//! and at `t` meet at a stationary contact.
//!
//! With `G = H_W,L(t-dt)^-1 H_W,L(t)` the finite motion of the link over the
//! window, the constant twist that produces it is
//! `xi = log(G) / dt` (body frame; `H(t) = H(t-dt) exp(dt xi)`). A stationary
//! contact keeps a surface point's displacement along the normal at zero
//! under that screw motion, `n . (v_xi + w_xi x c) = 0`: the velocity
//! method's set for the twist `xi`. As `dt -> 0`, `xi` tends to the body
//! twist and the two methods coincide (for a twist constant over the window
//! they are equal at any `dt`). In the plane, the exact meeting points of the
//! two outlines are also given.

use nalgebra::{Isometry3, Point3, Vector2};

use super::velocity::{Candidates, VelocityLocalizer};
use crate::spatial::{Twist, se3_log};
use crate::{Error, Result};

/// The finite-motion twist `log(H0^-1 H1) / dt` between two poses of the
/// link (`H_W,L`) `dt` seconds apart.
pub fn finite_motion_twist(
    pose_before: &Isometry3<f64>,
    pose_now: &Isometry3<f64>,
    dt: f64,
) -> Result<Twist> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(Error::InvalidArgument {
            what: "dt".into(),
            expected: "a positive window in s".into(),
            got: format!("{dt}"),
        });
    }
    Ok(se3_log(&pose_before.inv_mul(pose_now)) * (1.0 / dt))
}

/// Position-based localization on one surface, on the same candidate and
/// estimate types as the velocity method.
#[derive(Clone, Debug)]
pub struct PositionLocalizer {
    velocity: VelocityLocalizer,
}

impl PositionLocalizer {
    /// Over a velocity localizer (its surface, thresholds and exactness).
    pub fn new(velocity: VelocityLocalizer) -> Self {
        Self { velocity }
    }

    /// The underlying velocity localizer.
    pub fn velocity(&self) -> &VelocityLocalizer {
        &self.velocity
    }

    /// Candidates for the link moving from `pose_before` to `pose_now` over
    /// `dt` s (`H_W,L` each). `before` optionally gives the finite motion of
    /// the window before first contact, for the sign test of eq. 9.
    pub fn candidates_into(
        &self,
        pose_before: &Isometry3<f64>,
        pose_now: &Isometry3<f64>,
        dt: f64,
        before: Option<&Twist>,
        out: &mut Candidates,
    ) -> Result<()> {
        let xi = finite_motion_twist(pose_before, pose_now, dt)?;
        self.velocity.candidates_into(&xi, before, None, out)
    }

    /// The exact meeting points of a planar outline (link frame, x-y
    /// plane, closed polygon) at `pose_before` and at `pose_now` (planar
    /// motions in the world's x-y plane), in the link frame at `pose_now`.
    pub fn outline_intersections(
        vertices: &[Vector2<f64>],
        pose_before: &Isometry3<f64>,
        pose_now: &Isometry3<f64>,
    ) -> Vec<Vector2<f64>> {
        let n = vertices.len();
        if n < 3 {
            return Vec::new();
        }
        // The old outline expressed in the link frame at `pose_now`.
        let g = pose_now.inv_mul(pose_before);
        let old: Vec<Vector2<f64>> = vertices
            .iter()
            .map(|v| (g * Point3::new(v.x, v.y, 0.0)).coords.xy())
            .collect();
        let mut out = Vec::new();
        for i in 0..n {
            let (a, b) = (vertices[i], vertices[(i + 1) % n]);
            for j in 0..n {
                let (c, d) = (old[j], old[(j + 1) % n]);
                let (r, s) = (b - a, d - c);
                let den = r.perp(&s);
                if den.abs() < 1e-300 {
                    continue;
                }
                let t = (c - a).perp(&s) / den;
                let u = (c - a).perp(&r) / den;
                if (0.0..1.0).contains(&t) && (0.0..=1.0).contains(&u) {
                    out.push(a + r * t);
                }
            }
        }
        out
    }
}
