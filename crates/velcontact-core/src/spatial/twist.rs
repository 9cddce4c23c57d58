//! Twists `[v; w]` and wrenches `[f; tau]`.

use nalgebra::{Isometry3, Vector3, Vector6};

/// A twist `V = [v; w]`: linear velocity `v` (m/s) of the origin of the
/// frame it is expressed in, and angular velocity `w` (rad/s).
///
/// Which frame it is expressed in is not part of the type; say it in the
/// name (`twist_body`, `twist_world`). See the [module docs](super).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear part `v` (m/s).
    pub linear: Vector3<f64>,
    /// Angular part `w` (rad/s).
    pub angular: Vector3<f64>,
}

impl Twist {
    /// The zero twist.
    pub fn zero() -> Self {
        Self::default()
    }

    /// From its linear and angular parts.
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// From a 6-vector ordered `[v; w]`.
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            linear: v.fixed_rows::<3>(0).into(),
            angular: v.fixed_rows::<3>(3).into(),
        }
    }

    /// From a slice of 6 values ordered `[vx, vy, vz, wx, wy, wz]`.
    ///
    /// # Panics
    /// If `s.len() != 6`; use [`Twist::try_from_slice`] on user data.
    pub fn from_slice(s: &[f64]) -> Self {
        Self::from_vector(&Vector6::from_column_slice(s))
    }

    /// From a slice of 6 values, with an error naming `what` on a wrong length
    /// or a non-finite value.
    pub fn try_from_slice(what: &str, s: &[f64]) -> crate::Result<Self> {
        crate::error::check_len(what, s, 6)?;
        crate::error::check_finite(what, s)?;
        Ok(Self::from_slice(s))
    }

    /// As a 6-vector `[v; w]`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }

    /// Velocity of the point `c` (coordinates in the twist's frame) of the
    /// moving body, paper eq. 6: `c_dot = v + w x c = [I, -hat(c)] V`.
    #[inline]
    pub fn point_velocity(&self, c: &Vector3<f64>) -> Vector3<f64> {
        self.linear + self.angular.cross(c)
    }

    /// Velocity of the point `c` along the unit normal `n`, paper eq. 7:
    /// `c_n = n . (v + w x c) = [n; c x n] . [v; w]` (m/s).
    #[inline]
    pub fn normal_velocity(&self, c: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        n.dot(&self.point_velocity(c))
    }

    /// The same twist expressed in frame `a`, given it is expressed in `b`
    /// and `h = H_ab`: `V_a = Ad_{H_ab} V_b` (eq. 2).
    #[inline]
    pub fn transformed(&self, h: &Isometry3<f64>) -> Self {
        super::transform_twist(h, self)
    }

    /// Lie bracket `ad_V1 V2 = [w1 x v2 + v1 x w2; w1 x w2]`, the derivative
    /// of the adjoint action.
    pub fn cross(&self, other: &Twist) -> Twist {
        Twist {
            linear: self.angular.cross(&other.linear) + self.linear.cross(&other.angular),
            angular: self.angular.cross(&other.angular),
        }
    }
}

impl std::ops::Add for Twist {
    type Output = Twist;
    fn add(self, o: Twist) -> Twist {
        Twist {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::Sub for Twist {
    type Output = Twist;
    fn sub(self, o: Twist) -> Twist {
        Twist {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

impl std::ops::Mul<f64> for Twist {
    type Output = Twist;
    fn mul(self, s: f64) -> Twist {
        Twist {
            linear: self.linear * s,
            angular: self.angular * s,
        }
    }
}

/// The row `a = [n; c x n]` with `c_n = a . [v; w]` (eq. 7 rewritten).
///
/// `a` is the Pluecker line of the normal through `c`; it is constant in the
/// link frame, so it is precomputed once per surface sample.
#[inline]
pub fn normal_velocity_row(c: &Vector3<f64>, n: &Vector3<f64>) -> Vector6<f64> {
    let m = c.cross(n);
    Vector6::new(n.x, n.y, n.z, m.x, m.y, m.z)
}

/// A wrench `F = [f; tau]`: force `f` (N) and torque `tau` (N m) about the
/// origin of the frame it is expressed in. Power against a twist in the same
/// frame is `F . V = f . v + tau . w`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Force `f` (N).
    pub force: Vector3<f64>,
    /// Torque `tau` (N m) about the frame origin.
    pub torque: Vector3<f64>,
}

impl Wrench {
    /// From its force and torque.
    pub fn new(force: Vector3<f64>, torque: Vector3<f64>) -> Self {
        Self { force, torque }
    }

    /// The wrench of a pure force `f` applied at the point `c`:
    /// `[f; c x f]` (paper eq. 3).
    pub fn from_force_at_point(f: &Vector3<f64>, c: &Vector3<f64>) -> Self {
        Self {
            force: *f,
            torque: c.cross(f),
        }
    }

    /// As a 6-vector `[f; tau]`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.force.x,
            self.force.y,
            self.force.z,
            self.torque.x,
            self.torque.y,
            self.torque.z,
        )
    }

    /// From a 6-vector `[f; tau]`.
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            force: v.fixed_rows::<3>(0).into(),
            torque: v.fixed_rows::<3>(3).into(),
        }
    }

    /// Power `F . V` (W) against a twist expressed in the same frame.
    pub fn power(&self, v: &Twist) -> f64 {
        self.force.dot(&v.linear) + self.torque.dot(&v.angular)
    }
}
