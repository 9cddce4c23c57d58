//! Contact localization from link twists (Sec. IV and VI-A).
//!
//! For a link with body twist `V = [v; w]` (link frame) and a surface
//! sample `c` with outward normal `n`, the normal velocity is
//! `c_n = n . (v + w x c) = a . V` with `a = [n; c x n]` (eq. 7). A point in
//! sustained contact with a stationary object has `c_n = 0` (eq. 8), and at
//! first contact it was moving into the object, `c_n(t0-) > 0` (eq. 9).
//!
//! * [`VelocityLocalizer`]: Algorithm 1 with a fixed `eps`, a threshold
//!   relative to the motion (the default), or a statistical gate from the
//!   twist covariance; exact zero sets of `c_n` on the surface's pieces;
//!   clusters; unobservable samples kept apart.
//! * [`planar`]: the closed forms of eq. 10-12 and Fig. 1.
//! * [`ContactTracker`]: follows a contact through time.
//! * [`PositionLocalizer`]: the position-based baseline of Sec. III-A.
//! * [`TorqueLocalizer`]: the torque-based baseline of Sec. III-B.
//!
//! # Fixed `eps` or the gate?
//! `c_n = a . V` inherits the twist's noise: `sigma_i^2 = a_i^T Sigma_V a_i`,
//! which grows with the sample's distance from the link origin (the
//! `c x n` part) and with the joint-velocity noise. A fixed `eps` (m/s)
//! therefore admits a wide band near the origin and a narrow one far out,
//! and widens or empties as the link speeds up or slows down. The gate
//! `|c_n| <= k sigma_i` is the likelihood-ratio test for `c_n = 0` at each
//! sample; it beats a fixed `eps` whenever the noise is known and the link
//! is long compared with its distance from the joint, or its speed varies
//! over the contact.

mod cluster;
pub mod impact;
pub mod planar;
mod position;
mod spatial_pipeline;
mod spatial_stream;
mod torque;
mod tracker;
mod velocity;
mod zero_set;

pub use cluster::Cluster;
pub use impact::FLAG_DROPOUT;
pub use position::{PositionLocalizer, finite_motion_twist};
pub use spatial_pipeline::{IMPACT_LEAD, IMPACT_LOOKBACK, SpatialLocalizer};
pub use spatial_stream::SpatialStream;
pub use torque::{ForceModel, TorqueEstimate, TorqueLocalizer, TorqueStatus};
pub use tracker::{
    Alternative, ContactTracker, MAX_ALTERNATIVES, NOISE_WINDOW, TrackFlag, TrackStep,
    TrackerOptions,
};
pub use velocity::{Candidates, LocalizerOptions, MotionStatus, VelocityLocalizer};
pub use zero_set::{ZeroSet, extract as extract_zero_set, to_world as zero_set_to_world};
