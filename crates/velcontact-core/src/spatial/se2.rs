//! Planar helpers: SE(2) twists `[vx, vy, wz]`, the planar adjoint, exp and log.
//!
//! A planar motion in the x-y plane of a frame is the 3D twist
//! `[vx, vy, 0; 0, 0, wz]`; [`Twist2::from_spatial`] and
//! [`Twist2::to_spatial`] convert.

use nalgebra::{Isometry2, Matrix2, Matrix3, Vector2, Vector3};

use super::twist::Twist;

/// A planar twist `[vx, vy, wz]`: velocity (m/s) of the frame origin and
/// angular velocity (rad/s) about the frame's z axis.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist2 {
    /// Linear velocity `[vx, vy]` (m/s).
    pub linear: Vector2<f64>,
    /// Angular velocity `wz` (rad/s).
    pub angular: f64,
}

impl Twist2 {
    /// From `vx, vy, wz`.
    pub fn new(vx: f64, vy: f64, wz: f64) -> Self {
        Self {
            linear: Vector2::new(vx, vy),
            angular: wz,
        }
    }

    /// The in-plane part of a spatial twist: `[v_x, v_y, w_z]`. The
    /// out-of-plane parts `v_z, w_x, w_y` are dropped.
    pub fn from_spatial(t: &Twist) -> Self {
        Self::new(t.linear.x, t.linear.y, t.angular.z)
    }

    /// The spatial twist `[vx, vy, 0; 0, 0, wz]`.
    pub fn to_spatial(&self) -> Twist {
        Twist::new(
            Vector3::new(self.linear.x, self.linear.y, 0.0),
            Vector3::new(0.0, 0.0, self.angular),
        )
    }

    /// As `[vx, vy, wz]`.
    pub fn to_vector(&self) -> Vector3<f64> {
        Vector3::new(self.linear.x, self.linear.y, self.angular)
    }

    /// Velocity of the body point `c`: `v + wz e_z x c = [vx - wz c_y, vy + wz c_x]` (eq. 6 in the plane).
    pub fn point_velocity(&self, c: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.linear.x - self.angular * c.y,
            self.linear.y + self.angular * c.x,
        )
    }

    /// The instantaneous centre of rotation `[-vy/wz, vx/wz]`, the point with
    /// zero velocity (Fig. 1), or `None` when `|wz| <= tol * |v|` (near-pure
    /// translation: the centre is at infinity).
    pub fn center_of_rotation(&self, tol: f64) -> Option<Vector2<f64>> {
        let w = self.angular;
        if w == 0.0 || w.abs() <= tol * self.linear.norm() {
            None
        } else {
            Some(Vector2::new(-self.linear.y / w, self.linear.x / w))
        }
    }
}

/// The planar adjoint: for `h = H_12`, `[v1; w1] = Ad2_H [v2; w2]` with
/// `Ad2_H = [[R, (r_y, -r_x)^T], [0, 1]]` on `[vx, vy, wz]`.
pub fn adjoint2(h: &Isometry2<f64>) -> Matrix3<f64> {
    let r = h.rotation.to_rotation_matrix().into_inner();
    let t = h.translation.vector;
    Matrix3::new(
        r[(0, 0)],
        r[(0, 1)],
        t.y,
        r[(1, 0)],
        r[(1, 1)],
        -t.x,
        0.0,
        0.0,
        1.0,
    )
}

fn v_matrix(th: f64) -> Matrix2<f64> {
    let (a, b) = if th.abs() < 1e-4 {
        let t2 = th * th;
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0),
            th / 2.0 * (1.0 - t2 / 12.0),
        )
    } else {
        (th.sin() / th, (1.0 - th.cos()) / th)
    };
    Matrix2::new(a, -b, b, a)
}

/// The exponential of SE(2): `R = R(wz)`, `r = V v` with
/// `V = [[sin t / t, -(1 - cos t)/t], [(1 - cos t)/t, sin t / t]]`, `t = wz`.
pub fn se2_exp(xi: &Twist2) -> Isometry2<f64> {
    let r = v_matrix(xi.angular) * xi.linear;
    Isometry2::new(r, xi.angular)
}

/// The logarithm of SE(2), angle in `(-pi, pi]`; inverse of [`se2_exp`].
pub fn se2_log(h: &Isometry2<f64>) -> Twist2 {
    let th = h.rotation.angle();
    let v = v_matrix(th).try_inverse().unwrap_or_else(Matrix2::identity) * h.translation.vector;
    Twist2 {
        linear: v,
        angular: th,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::{adjoint, se3_exp, transform_twist};
    use approx::assert_relative_eq;
    use nalgebra::Isometry3;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn planar_matches_spatial(x in -2.0..2.0f64, y in -2.0..2.0f64, th in -3.0..3.0f64,
                                  vx in -1.0..1.0f64, vy in -1.0..1.0f64, wz in -3.0..3.0f64) {
            let h2 = Isometry2::new(Vector2::new(x, y), th);
            let h3 = Isometry3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, th));
            let t2 = Twist2::new(vx, vy, wz);
            let a = adjoint2(&h2) * t2.to_vector();
            let b = Twist2::from_spatial(&transform_twist(&h3, &t2.to_spatial())).to_vector();
            assert_relative_eq!(a, b, epsilon = 1e-12);
            let _ = adjoint(&h3);
            let e2 = se2_exp(&t2);
            let e3 = se3_exp(&t2.to_spatial());
            assert_relative_eq!(e2.translation.vector, e3.translation.vector.xy(), epsilon = 1e-12);
            assert_relative_eq!(e2.rotation.angle(), e3.rotation.euler_angles().2, epsilon = 1e-12);
            let back = se2_log(&se2_exp(&Twist2::new(vx, vy, wz.clamp(-3.1, 3.1))));
            assert_relative_eq!(back.to_vector(), Twist2::new(vx, vy, wz.clamp(-3.1, 3.1)).to_vector(), epsilon = 1e-10);
            if let Some(c) = t2.center_of_rotation(1e-9) {
                assert_relative_eq!(t2.point_velocity(&c).norm(), 0.0, epsilon = 1e-9);
            }
        }
    }
}
