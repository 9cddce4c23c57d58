//! Forward kinematics, body Jacobians, link twists (eq. 1 and 5), batch
//! evaluation over logs, and loop-closure solving.
//!
//! Algorithms fill a [`Data`] and accessors read it, as in Pinocchio:
//!
//! | call | needs first | fills / returns |
//! |---|---|---|
//! | [`forward_kinematics`] | nothing | every body pose `H_world,body` |
//! | [`Data::link_pose`] | `forward_kinematics` | `H_world,link` |
//! | [`compute_link_jacobian`] | `forward_kinematics` | `J` in `data.jacobian()` |
//! | [`link_twist`] | nothing (runs both) | the link's body twist |
//!
//! Once a [`Data`] exists none of these allocate, so they fit a 1 kHz
//! control loop, and a [`Model`](crate::model::Model) is shared by any
//! number of threads, each with its own `Data`.

mod batch;
mod data;
mod fk;
mod jacobian;
mod loops;

pub use batch::{link_jacobians_batch, link_poses_batch, link_twists_batch};
pub use data::Data;
pub use fk::forward_kinematics;
pub(crate) use fk::forward_kinematics_unchecked;
pub(crate) use jacobian::fill_jacobian;
pub use jacobian::{
    ReferenceFrame, compute_link_jacobian, link_point_jacobian, link_twist, link_twist_in,
};
pub use loops::{LoopSolution, solve_loop_positions, solve_loop_velocities};
