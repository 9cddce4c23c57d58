//! SE(3): adjoints, change of frame of twists and wrenches, exp and log.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion};

use super::so3::{hat, quaternion_log, so3_exp};
use super::twist::{Twist, Wrench};

/// The adjoint of eq. 2: for `h = H_12` with rotation `R` and translation `r`,
/// `Ad_H = [[R, hat(r) R], [0, R]]`, mapping a twist `[v; w]` expressed in
/// frame 2 to frame 1. Prefer [`transform_twist`] on a single twist: it
/// costs two rotations instead of a 6x6 product.
pub fn adjoint(h: &Isometry3<f64>) -> Matrix6<f64> {
    let r = h.rotation.to_rotation_matrix().into_inner();
    let pr = hat(&h.translation.vector) * r;
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&pr);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    m
}

/// `Ad_{H^-1} = (Ad_H)^-1 = [[R^T, -R^T hat(r)], [0, R^T]]`, in closed form
/// (no general 6x6 inverse). Maps a twist expressed in frame 1 to frame 2
/// for `h = H_12`.
pub fn adjoint_inverse(h: &Isometry3<f64>) -> Matrix6<f64> {
    let rt = h.rotation.to_rotation_matrix().into_inner().transpose();
    let m12 = -rt * hat(&h.translation.vector);
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&m12);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
    m
}

/// `V_a = Ad_{H_ab} V_b`: `w_a = R w_b`, `v_a = R v_b + r x (R w_b)`.
#[inline]
pub fn transform_twist(h_ab: &Isometry3<f64>, v_b: &Twist) -> Twist {
    let w = h_ab.rotation * v_b.angular;
    let v = h_ab.rotation * v_b.linear + h_ab.translation.vector.cross(&w);
    Twist {
        linear: v,
        angular: w,
    }
}

/// `V_b = Ad_{H_ab}^-1 V_a`: `w_b = R^T w_a`, `v_b = R^T (v_a - r x w_a)`.
#[inline]
pub fn transform_twist_inverse(h_ab: &Isometry3<f64>, v_a: &Twist) -> Twist {
    let w = h_ab.rotation.inverse_transform_vector(&v_a.angular);
    let v = h_ab
        .rotation
        .inverse_transform_vector(&(v_a.linear - h_ab.translation.vector.cross(&v_a.angular)));
    Twist {
        linear: v,
        angular: w,
    }
}

/// `F_a = Ad_{H_ab}^-T F_b`: `f_a = R f_b`, `tau_a = R tau_b + r x (R f_b)`.
/// This keeps power invariant: `F_a . V_a = F_b . V_b`.
#[inline]
pub fn transform_wrench(h_ab: &Isometry3<f64>, f_b: &Wrench) -> Wrench {
    let f = h_ab.rotation * f_b.force;
    let tau = h_ab.rotation * f_b.torque + h_ab.translation.vector.cross(&f);
    Wrench {
        force: f,
        torque: tau,
    }
}

/// `V(w)` of the SE(3) exponential and its coefficients, with series for
/// small angles: `V = I + b hat(w) + c hat(w)^2`,
/// `b = (1 - cos t)/t^2`, `c = (t - sin t)/t^3`.
fn left_jacobian_coeffs(t2: f64) -> (f64, f64) {
    if t2 < 1e-8 {
        (
            0.5 - t2 / 24.0 * (1.0 - t2 / 30.0),
            1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0),
        )
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    }
}

/// The exponential of SE(3): the pose reached after following the constant
/// twist `xi = [v; w]` for unit time, `exp(hat(xi))`:
/// `R = exp(hat(w))`, `r = (I + b hat(w) + c hat(w)^2) v` with
/// `b = (1 - cos t)/t^2`, `c = (t - sin t)/t^3`, `t = |w|`; series for small
/// `t`, so a pure translation gives `r = v` exactly.
pub fn se3_exp(xi: &Twist) -> Isometry3<f64> {
    let w = &xi.angular;
    let (b, c) = left_jacobian_coeffs(w.norm_squared());
    let k = hat(w);
    let vmat = Matrix3::identity() + k * b + k * k * c;
    let rot = UnitQuaternion::from_rotation_matrix(&so3_exp(w));
    Isometry3::from_parts(Translation3::from(vmat * xi.linear), rot)
}

/// The logarithm of SE(3): the twist `xi = [v; w]` with `se3_exp(xi) = h`,
/// rotation angle in `[0, pi]`.
///
/// `w = log(R)` (see [`so3_log`](super::so3_log)), and
/// `v = (I - hat(w)/2 + e hat(w)^2) r` with
/// `e = (1 - t sin t / (2 (1 - cos t))) / t^2`, whose series at small `t` is
/// `1/12 + t^2/720 + t^4/30240`.
pub fn se3_log(h: &Isometry3<f64>) -> Twist {
    let w = quaternion_log(&h.rotation);
    let t2 = w.norm_squared();
    let e = if t2 < 1e-6 {
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        let t = t2.sqrt();
        (1.0 - t * t.sin() / (2.0 * (1.0 - t.cos()))) / t2
    };
    let k = hat(&w);
    let vinv = Matrix3::identity() - k * 0.5 + k * k * e;
    Twist {
        linear: vinv * h.translation.vector,
        angular: w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix4, Vector3, Vector6};
    use proptest::prelude::*;

    fn vec3(s: f64) -> impl Strategy<Value = Vector3<f64>> {
        (-s..s, -s..s, -s..s).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }
    fn pose() -> impl Strategy<Value = Isometry3<f64>> {
        (vec3(2.0), vec3(3.0)).prop_map(|(t, w)| Isometry3::new(t, w))
    }
    fn twist() -> impl Strategy<Value = Twist> {
        (vec3(2.0), vec3(3.0)).prop_map(|(v, w)| Twist::new(v, w))
    }

    /// Independent reference: the 4x4 matrix exponential by scaling and
    /// squaring of a Taylor series.
    fn expm4(a: &Matrix4<f64>) -> Matrix4<f64> {
        let s = 10;
        let a = a / f64::from(1u32 << s);
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for k in 1..20 {
            term = term * a / f64::from(k);
            sum += term;
        }
        for _ in 0..s {
            sum = sum * sum;
        }
        sum
    }

    proptest! {
        #[test]
        fn adjoint_inverse_is_inverse(h in pose()) {
            assert_relative_eq!(adjoint(&h) * adjoint_inverse(&h), Matrix6::identity(), epsilon = 1e-12);
            assert_relative_eq!(adjoint_inverse(&h), adjoint(&h.inverse()), epsilon = 1e-12);
        }

        #[test]
        fn adjoint_of_product_is_product_of_adjoints(a in pose(), b in pose()) {
            assert_relative_eq!(adjoint(&(a * b)), adjoint(&a) * adjoint(&b), epsilon = 1e-10);
        }

        #[test]
        fn transform_functions_match_matrices(h in pose(), v in twist(), f in twist()) {
            let f = Wrench::new(f.linear, f.angular);
            assert_relative_eq!(transform_twist(&h, &v).to_vector(), adjoint(&h) * v.to_vector(), epsilon = 1e-10);
            assert_relative_eq!(transform_twist_inverse(&h, &v).to_vector(), adjoint_inverse(&h) * v.to_vector(), epsilon = 1e-10);
            let fa: Vector6<f64> = adjoint_inverse(&h).transpose() * f.to_vector();
            assert_relative_eq!(transform_wrench(&h, &f).to_vector(), fa, epsilon = 1e-10);
            // Power is frame independent.
            let p_b = f.power(&v);
            let p_a = transform_wrench(&h, &f).power(&transform_twist(&h, &v));
            assert_relative_eq!(p_a, p_b, epsilon = 1e-9, max_relative = 1e-12);
        }

        #[test]
        fn exp_matches_matrix_exponential(xi in twist()) {
            let mut m = Matrix4::zeros();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&hat(&xi.angular));
            m.fixed_view_mut::<3, 1>(0, 3).copy_from(&xi.linear);
            let reference = expm4(&m);
            assert_relative_eq!(se3_exp(&xi).to_homogeneous(), reference, epsilon = 1e-9);
        }

        #[test]
        fn exp_of_log_is_identity_map(h in pose()) {
            assert_relative_eq!(se3_exp(&se3_log(&h)).to_homogeneous(), h.to_homogeneous(), epsilon = 1e-10);
        }

        #[test]
        fn point_velocity_is_derivative_of_exp(xi in twist(), c in vec3(1.0)) {
            // d/dt exp(t xi) c at t = 0 equals v + w x c (eq. 6).
            let dt = 1e-6;
            let p1 = se3_exp(&(xi * dt)) * nalgebra::Point3::from(c);
            let p0 = se3_exp(&(xi * -dt)) * nalgebra::Point3::from(c);
            let fd = (p1 - p0) / (2.0 * dt);
            assert_relative_eq!(fd, xi.point_velocity(&c), epsilon = 1e-6);
            let n = Vector3::new(0.6, 0.0, 0.8);
            let a = super::super::normal_velocity_row(&c, &n);
            assert_relative_eq!(a.dot(&xi.to_vector()), xi.normal_velocity(&c, &n), epsilon = 1e-12);
        }
    }

    #[test]
    fn small_angle_log_and_exp() {
        for t in [0.0, 1e-14, 1e-10, 1e-7, 1e-5, 1e-3, 3.1] {
            let xi = Twist::new(
                Vector3::new(0.3, -1.0, 2.0),
                Vector3::new(1.0, 2.0, -2.0).normalize() * t,
            );
            let h = se3_exp(&xi);
            let back = se3_log(&h);
            assert_relative_eq!(
                back.to_vector(),
                xi.to_vector(),
                epsilon = 1e-12,
                max_relative = 1e-9
            );
        }
        // Pure translation is exact.
        let h = se3_exp(&Twist::new(Vector3::new(1.0, 2.0, 3.0), Vector3::zeros()));
        assert_eq!(h.translation.vector, Vector3::new(1.0, 2.0, 3.0));
    }
}
