//! A run-time contact estimator for the whole robot: is anything touching
//! it, which link, where, and how hard, one control tick at a time.
//!
//! Every face sample of every estimator link is a hypothesis "the contact
//! is here"; a contact slot keeps a log-weight per hypothesis (a discrete
//! Bayes filter) and adds, each step, the log-likelihoods of three pieces
//! of evidence (each can be turned off, see [`Evidence`]):
//!
//! * **the velocity constraint** of *Contact Localization using Velocity
//!   Constraints* (eq. 8): the point's normal velocity
//!   `c_n = n . (v + w x c)` is zero in sustained contact, and positive
//!   just before it (eq. 9, scored once with the twist
//!   [`EstimatorOptions::lookback`] before detection);
//! * **torque consistency**: the momentum observer's external torque is
//!   `J_c(q)^T f` with `f` in the friction cone about the inward normal,
//!   over the joints between the link and the root (the residual contact
//!   particle filters use);
//! * **the residual's support**: in a tree, a contact on link `i` loads
//!   only the joints between `i` and the root; torque on the others counts
//!   against the link.
//!
//! Steps closer than [`EstimatorOptions::correlation_time`] share one
//! observation's weight and old evidence fades over
//! [`EstimatorOptions::memory`], so the posterior is the same at any step
//! rate; between steps a hypothesis may slide to a neighbouring sample at
//! [`EstimatorOptions::max_slide_speed`]. The estimate is the best
//! hypothesis, refined by the posterior mean of its neighbourhood; its
//! alternatives are the best on every other link and the best on its own
//! link farther than [`EstimatorOptions::ambiguity_distance`], and the
//! estimate is [`EstimateFlag::Ambiguous`] while one of them is within
//! [`EstimatorOptions::ambiguity_ratio`] of it.
//!
//! Detection ([`Detection`]; by default chosen from the first step): the
//! given flags (one for the robot, or one per link, which opens one
//! contact per flagged link: simultaneous contacts on different links,
//! each fitting the torque the others leave), the momentum observer
//! against per-joint bands calibrated on a contact-free start and widened
//! by the efforts' timing error (fixed base only; see `detect.rs`), or
//! always. Without per-link flags
//! a second contact opens when the first leaves too much of the external
//! torque unexplained ([`EstimatorOptions::max_contacts`]); the contacts'
//! forces are fitted jointly, each in its cone, and each contact's
//! hypotheses are scored against the torque the others leave. Contacts
//! found this way are flagged ambiguous while they are more unknowns (five
//! each: a point on the surface, a force) than the joints they load.
//!
//! Which evidence for which robot: velocities alone localize a contact on
//! links whose motion during the contact varies (the candidate curves
//! cross); torques alone need five or more joints between the link and the
//! root (a point and a force are five unknowns); a torque-sensing arm should
//! use both, a floating-base robot or one without torques the velocities
//! with flags.

/// Times closer than this (s) are the same instant when a window's edge
/// is decided: a log's nanosecond stamps, read as seconds, land a rounding
/// error either side of a rate's multiples, and the command and Python's
/// `run` on the same log must keep the same samples.
const TIME_SLACK: f64 = 1e-6;

mod belief;
mod contact_estimator;
mod detect;
mod evidence;
mod history;
mod options;
mod types;

pub use contact_estimator::ContactEstimator;
pub use options::{Detection, EstimatorOptions, Evidence};
pub use types::{
    ContactEstimate, EstimateAlternative, EstimateFlag, MAX_ESTIMATE_ALTERNATIVES, StepInput,
};
