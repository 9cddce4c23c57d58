//! SO(3): the hat map and the exponential and logarithm of rotations.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The skew-symmetric matrix of `v`: `hat(v) x = v x x` for every `x`.
///
/// ```text
/// hat([x, y, z]) = [[ 0, -z,  y],
///                   [ z,  0, -x],
///                   [-y,  x,  0]]
/// ```
#[inline]
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Two unit tangents `(t1, t2)` with `(t1, t2, n)` right-handed, for a
/// unit normal `n`: `t1 = n x e / |n x e|` with `e` the axis x unless `n`
/// is near it (then y), `t2 = n x t1`. Friction cones about `n` are built
/// on them.
pub fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let e = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&e).normalize();
    (t1, n.cross(&t1))
}

/// The inverse of [`hat`]: the vector of a skew-symmetric matrix.
///
/// Reads the antisymmetric part `(M - M^T) / 2`, so a matrix that is only
/// nearly skew gives the vector of its closest skew matrix.
#[inline]
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// The exponential map of SO(3), Rodrigues' formula:
/// `exp(hat(w)) = I + sin(t)/t hat(w) + (1 - cos t)/t^2 hat(w)^2`, `t = |w|`
/// (rad). Series expansions are used for `t < 1e-4`, so the result is
/// accurate to machine precision for every `w`, including zero.
pub fn so3_exp(w: &Vector3<f64>) -> Rotation3<f64> {
    let t2 = w.norm_squared();
    let t = t2.sqrt();
    let (a, b) = if t < 1e-4 {
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0),
            0.5 - t2 / 24.0 * (1.0 - t2 / 30.0),
        )
    } else {
        (t.sin() / t, (1.0 - t.cos()) / t2)
    };
    let k = hat(w);
    Rotation3::from_matrix_unchecked(Matrix3::identity() + k * a + k * k * b)
}

/// The logarithm of SO(3): the rotation vector `w` (axis times angle, rad,
/// angle in `[0, pi]`) with `so3_exp(w) = r`.
///
/// Computed through the unit quaternion `(q_w, q_v)` with `q_w >= 0`:
/// `w = 2 atan2(|q_v|, q_w) q_v / |q_v|`, which stays accurate near the
/// identity (where `acos` of the trace loses half the digits) and near `pi`.
pub fn so3_log(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(r);
    quaternion_log(&q)
}

/// The rotation vector of a unit quaternion (see [`so3_log`]).
pub(crate) fn quaternion_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let s = v.norm();
    let f = if s < 1e-8 {
        2.0 / w * (1.0 - s * s / (3.0 * w * w))
    } else {
        2.0 * s.atan2(w) / s
    };
    v * f
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn hat_is_cross_product(a in vec3(), b in vec3()) {
            assert_relative_eq!(hat(&a) * b, a.cross(&b), epsilon = 1e-12);
            assert_relative_eq!(vee(&hat(&a)), a, epsilon = 1e-15);
        }

        #[test]
        fn exp_matches_nalgebra_and_log_inverts(w in vec3()) {
            prop_assume!(w.norm() < std::f64::consts::PI - 1e-6);
            let r = so3_exp(&w);
            assert_relative_eq!(r, Rotation3::new(w), epsilon = 1e-12);
            assert_relative_eq!(so3_log(&r), w, epsilon = 1e-10);
        }
    }

    #[test]
    fn small_and_pi_angles() {
        for t in [0.0, 1e-12, 1e-9, 1e-6, 1e-5, 1e-3] {
            let w = Vector3::new(0.3, -0.4, 0.5).normalize() * t;
            let r = so3_exp(&w);
            assert_relative_eq!(r, Rotation3::new(w), epsilon = 1e-15);
            assert_relative_eq!(so3_log(&r), w, epsilon = 1e-15, max_relative = 1e-9);
        }
        let w = Vector3::new(0.0, 0.0, std::f64::consts::PI);
        let l = so3_log(&so3_exp(&w));
        assert_relative_eq!(l.norm(), std::f64::consts::PI, epsilon = 1e-9);
        assert_relative_eq!(so3_exp(&l), so3_exp(&w), epsilon = 1e-12);
    }
}
