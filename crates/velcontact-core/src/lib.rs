//! # velcontact-core
//!
//! Proprioceptive contact localization for robots, from joint positions and
//! velocities: a point `c` of a rigid link in sustained contact with a
//! stationary object has zero velocity along the surface normal `n`, so the
//! candidate contact set on the link surface is
//! `{c : |n(c) . (v + w x c)| < eps}` for the link's body twist `[v; w]`
//! (Algorithm 1 of *Contact Localization using Velocity Constraints*).
//!
//! This crate holds the math, with no Python in it:
//! * [`spatial`]: twists `[v; w]`, wrenches, adjoints (eq. 2), exp/log;
//! * [`model`]: URDF robot models (fixed or floating base, mimic joints,
//!   loop closures, collision geometry);
//! * [`kinematics`]: forward kinematics, body Jacobians (eq. 1), link
//!   twists (eq. 5), batch evaluation and loop-closure solving;
//! * [`geometry`]: link surfaces sampled on the collision geometry, with
//!   the rows `a = [n; c x n]` and normal cones at edges and corners;
//! * [`localize`]: Algorithm 1 and eq. 9, the statistical gate, exact zero
//!   sets, clusters, tracking, the planar closed forms, and the position-
//!   and torque-based baselines;
//! * [`filter`]: the particle filter of Sec. VI-B;
//! * [`dynamics`]: mass matrix, bias forces, RNEA, momentum observer;
//! * [`signal`]: finite differences, low-pass filters, quantization.
//!
//! ```
//! use velcontact_core::model::{LoadOptions, Model};
//! use velcontact_core::kinematics::{Data, link_twist};
//!
//! let urdf = r#"<robot name="arm">
//!   <link name="base"/><link name="tip"/>
//!   <joint name="j" type="revolute">
//!     <parent link="base"/><child link="tip"/>
//!     <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
//!     <limit lower="-3" upper="3" effort="1" velocity="1"/>
//!   </joint></robot>"#;
//! let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
//! let mut data = Data::new(&model);
//! let tip = model.link_id("tip")?;
//! let twist = link_twist(&model, &mut data, tip, &[0.3], &[2.0], None, None)?;
//! assert!((twist.angular.z - 2.0).abs() < 1e-12);
//! # Ok::<(), velcontact_core::Error>(())
//! ```

#[macro_use]
mod simd;

pub mod dynamics;
pub mod error;
pub mod filter;
pub mod geometry;
pub mod kinematics;
pub mod limits;
pub mod localize;
mod math;
pub mod model;
pub mod rng;
pub mod signal;
pub mod spatial;

pub use error::{Error, Result};

/// Runs `f` on the current rayon pool: at once on a thread of a pool, or,
/// from a thread outside any (Python, a control loop, `main`), moved onto
/// the global pool as a whole while the calling thread waits. Work with
/// several parallel passes then hands itself over once, not once per pass
/// (each hand-over costs tens of microseconds on a virtual machine).
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        f()
    } else {
        rayon::scope(|_| f())
    }
}
