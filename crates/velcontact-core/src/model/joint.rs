//! Movable joints of a [`Model`](super::Model).

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// The motion a movable joint allows. Fixed joints are merged at load time
/// and floating or planar URDF joints are refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, position in rad, within limits.
    Revolute,
    /// Rotation about the axis without limits; one angle in `q` (rad).
    Continuous,
    /// Translation along the axis, position in m.
    Prismatic,
}

/// Position limits of a joint (rad or m). A bound the URDF does not give is
/// infinite: a missing `<limit>` means no limit, not zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position bound, `-inf` when none.
    pub lower: f64,
    /// Upper position bound, `+inf` when none.
    pub upper: f64,
    /// Velocity bound (rad/s or m/s), `+inf` when none.
    pub velocity: f64,
    /// Effort bound (N m or N), `+inf` when none.
    pub effort: f64,
}

impl JointLimits {
    /// No limits at all.
    pub const NONE: JointLimits = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };

    /// Whether `x` is within `[lower, upper]`.
    pub fn contains(&self, x: f64) -> bool {
        x >= self.lower && x <= self.upper
    }
}

/// How a joint's position is obtained from the configuration vector `q`.
#[derive(Clone, Debug, PartialEq)]
pub enum JointCoordinate {
    /// The joint has its own entry `q[index]`.
    Independent {
        /// Index in `q` and `qd`.
        index: usize,
    },
    /// A `<mimic>` joint: `theta = multiplier * q[index] + offset`, with
    /// `index` the entry of the joint it follows (resolved through chains of
    /// mimics). It has no entry of its own.
    Mimic {
        /// Index in `q` of the joint followed.
        index: usize,
        /// Gain (URDF default 1).
        multiplier: f64,
        /// Offset in rad or m (URDF default 0).
        offset: f64,
        /// The name of the joint followed, as written in the URDF.
        leader: String,
    },
}

/// A movable joint: it moves body `child_body` relative to `parent_body`.
///
/// The child body's frame is the joint frame: at `theta = 0` it sits at
/// `placement` in the parent body's frame (the URDF `<origin>` composed with
/// any fixed joints merged above it), and the joint adds `exp(theta * S)`
/// with the screw `S = [0; axis]` (revolute) or `[axis; 0]` (prismatic),
/// axis in the joint frame.
#[derive(Clone, Debug)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// The body this joint hangs from (0 is the root body).
    pub parent_body: usize,
    /// The body this joint moves.
    pub child_body: usize,
    /// `H_parent,joint` at `theta = 0`.
    pub placement: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Where its position comes from.
    pub coordinate: JointCoordinate,
    /// Position, velocity and effort limits.
    pub limits: JointLimits,
}

impl Joint {
    /// The joint's position `theta` from the configuration `q`.
    #[inline]
    pub fn position(&self, q: &[f64]) -> f64 {
        match self.coordinate {
            JointCoordinate::Independent { index } => q[index],
            JointCoordinate::Mimic {
                index,
                multiplier,
                offset,
                ..
            } => multiplier * q[index] + offset,
        }
    }

    /// `(index in q, d theta / d q[index])`.
    #[inline]
    pub fn column(&self) -> (usize, f64) {
        match self.coordinate {
            JointCoordinate::Independent { index } => (index, 1.0),
            JointCoordinate::Mimic {
                index, multiplier, ..
            } => (index, multiplier),
        }
    }

    /// Whether the joint rotates (revolute or continuous).
    #[inline]
    pub fn is_rotational(&self) -> bool {
        !matches!(self.kind, JointKind::Prismatic)
    }

    /// The joint's own motion `exp(theta * S)` in its frame.
    #[inline]
    pub fn motion(&self, theta: f64) -> Isometry3<f64> {
        if self.is_rotational() {
            let (s, c) = (0.5 * theta).sin_cos();
            let a = self.axis.as_ref() * s;
            let q = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(c, a.x, a.y, a.z));
            Isometry3::from_parts(Translation3::identity(), q)
        } else {
            Isometry3::from_parts(
                Translation3::from(self.axis.as_ref() * theta),
                UnitQuaternion::identity(),
            )
        }
    }
}
