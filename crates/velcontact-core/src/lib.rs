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
//! * [`estimator`]: the run-time contact estimator for a control loop:
//!   detection (flags or the momentum observer on the efforts), which link
//!   is touched, where and how hard, every tick;
//! * [`dynamics`]: mass matrix, bias forces, RNEA, momentum observer;
//! * [`signal`]: finite differences, low-pass filters, quantization.
//!
//! From a URDF to Algorithm 1's candidates on a link, in one step:
//!
//! ```
//! use velcontact_core::geometry::{SamplingOptions, Surface};
//! use velcontact_core::kinematics::{Data, link_twist};
//! use velcontact_core::localize::{LocalizerOptions, VelocityLocalizer};
//! use velcontact_core::model::{LoadOptions, Model};
//!
//! let urdf = r#"<robot name="arm">
//!   <link name="base"/>
//!   <link name="tip">
//!     <collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.02 0.02"/></geometry></collision>
//!   </link>
//!   <joint name="j" type="continuous">
//!     <parent link="base"/><child link="tip"/><origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
//!   </joint></robot>"#;
//! let model = Model::from_urdf_str(urdf, &LoadOptions::default())?;
//! let tip = model.link_id("tip")?;
//! let mut data = Data::new(&model);
//! // Body twist [v; w] of the link in its own frame (eq. 5): turning about z.
//! let twist = link_twist(&model, &mut data, tip, &[0.3], &[2.0], None, None)?;
//! assert!((twist.angular.z - 2.0).abs() < 1e-12);
//!
//! // Algorithm 1 on the link's surface: the points whose normal velocity
//! // n . (v + w x c) is zero. A link turning about its joint's axis can
//! // only touch a stationary object where its normal points along the
//! // radius from the axis: the middle lines y = 0 of its end faces x = 0
//! // and x = 0.2, and those faces' long edges, whose normal cones hold the
//! // radius.
//! let surface = Surface::from_link(&model, tip, &SamplingOptions::default())?;
//! let localizer = VelocityLocalizer::new(surface, LocalizerOptions::default())?;
//! let candidates = localizer.candidates(&twist, None, None)?;
//! let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
//! for p in &candidates.zero_set.points {
//!     assert!(near(p.x, 0.0) || near(p.x, 0.2));
//!     assert!(near(p.y, 0.0) || near(p.y.abs(), 0.01));
//! }
//! assert_eq!(candidates.clusters.len(), 6); // 2 lines and 4 edges
//! # Ok::<(), velcontact_core::Error>(())
//! ```

#[macro_use]
mod simd;

pub mod dynamics;
pub mod error;
pub mod estimator;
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
/// The `nalgebra` this crate's API takes and returns (vectors, isometries,
/// matrices), so that a user's types are the same version as ours.
pub use nalgebra;

/// The README's Rust blocks, compiled and run as doctests so that they
/// cannot drift from the API.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;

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
