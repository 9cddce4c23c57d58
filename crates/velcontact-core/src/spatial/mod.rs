//! Screw theory: twists, wrenches, adjoints, and the exponential maps of
//! SO(3), SE(3) and SE(2).
//!
//! # Conventions (used everywhere in velcontact)
//!
//! * **Poses.** `H_ab` ([`Isometry3<f64>`](nalgebra::Isometry3)) maps
//!   coordinates in frame `b` to frame `a`: `p_a = H_ab p_b = R_ab p_b + r_ab`.
//!   In names: `pose_world_link` is `H_WL`.
//! * **Twists** are ordered **linear first**: `V = [v; w]` (Murray, Li and
//!   Sastry; the paper's notation). A *body* twist of frame `L` relative to
//!   frame `S`, `V^b_{S,L}`, is expressed in `L`: `v` is the velocity of the
//!   origin of `L` and `w` the angular velocity, both in `L` coordinates.
//!   Units: m/s and rad/s.
//! * **Wrenches** are ordered dually `F = [f; tau]` (N, N m), so that power is
//!   `F . V`.
//! * **Adjoint** (paper eq. 2): for `H = H_12`,
//!   `Ad_H = [[R, hat(r) R], [0, R]]` maps a twist expressed in frame 2 to the
//!   same twist expressed in frame 1: `V_1 = Ad_{H_12} V_2`. Wrenches change
//!   frame with the inverse transpose: `F_1 = Ad_{H_12}^{-T} F_2`.
//! * **Exponential coordinates** of SE(3) are twists too: `H = exp(hat(V))`
//!   with `V = [v; w]`.
//!
//! A point `c` fixed to a link with body twist `[v; w]` moves at
//! `c_dot = v + w x c` (paper eq. 6), and its velocity along the surface
//! normal `n` is `c_n = n . (v + w x c) = [n; c x n] . [v; w]` (eq. 7); see
//! [`Twist::point_velocity`] and [`Twist::normal_velocity`].

mod inertia;
mod se2;
mod se3;
mod so3;
mod twist;

pub use inertia::Inertia;
pub use se2::{Twist2, adjoint2, se2_exp, se2_log};
pub use se3::{
    adjoint, adjoint_inverse, se3_exp, se3_log, transform_twist, transform_twist_inverse,
    transform_wrench,
};
pub use so3::{hat, so3_exp, so3_log, tangent_basis, vee};
pub use twist::{Twist, Wrench, normal_velocity_row};
