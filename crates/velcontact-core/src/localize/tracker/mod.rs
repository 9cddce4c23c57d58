//! Tracking a contact through time (Sec. IV, the DD Hand experiment) as a
//! choice among hypotheses.
//!
//! Every connected piece of the exact zero set of `c_n` is a contact
//! hypothesis: it is consistent with *some* stationary obstacle (the
//! envelope of the moving surface), so no single instant can tell them
//! apart. The tracker keeps every hypothesis alive as a track on the link
//! surface and scores each over the whole contact by how well it predicts
//! the velocity constraint, step by step:
//!
//! * **Face tracks** (one normal `n`): under the hypothesis, `c_n = n . (v +
//!   w x c)` is zero at the contact, which is known to within how far it may
//!   have slid since the last step, `s`. With `g = |n x w|` the rate at
//!   which `c_n` changes along the face and `sigma` the noise of `c_n`, the
//!   predictive density of the observation is `N(c_n(c_pred); 0, sigma^2 +
//!   g^2 s^2)`.
//! * **Edge and corner tracks** (a cone of normals): the hypothesis leaves
//!   the normal free within the cone, so `c_n` is anywhere in the cone's
//!   range `[lo, hi]`: the density is `P(0 in [lo, hi] + noise) / (hi -
//!   lo)`. A face predicts `c_n = 0` sharply; a cone, over its whole range;
//!   so a measure-zero edge that is a candidate at almost every instant
//!   whatever the motion carries little evidence per step, and loses to a
//!   face that keeps its zero where it was predicted. When the edge is
//!   the contact, no face zero persists nearby and the edge wins.
//! * **Eq. 9** at impact: a track born at the impact is weighed by the
//!   probability that its point was approaching, `P(c_n(t0-) > margin)`,
//!   with `t0-` the twist before the impact *found in the twists* (the
//!   largest jump of the point speed within [`TrackerOptions::lookback`]
//!   before the contact flag and [`TrackerOptions::lead`] after it), not the
//!   step before the flag, which may already be in contact.
//! * **Persistence**: a track born after the impact starts
//!   [`TrackerOptions::switch_penalty`] nats below the best track, the prior
//!   odds that the contact moved to a new place.
//!
//! Each step's log-likelihood is taken against a uniform outlier density
//! over `[-v_max, v_max]` (with weight [`TrackerOptions::outlier`]), so one
//! bad step costs at most a bounded amount; a step in which the link barely
//! moves gives every hypothesis about the same density and so carries no
//! evidence. Gates and noise are in m, m/s, or fractions of the link's
//! largest point speed `v_max`: nothing depends on the sample spacing.

mod contact_tracker;
mod gather;
mod options;
mod track;
mod update;

pub use contact_tracker::ContactTracker;
pub use options::{
    Alternative, MAX_ALTERNATIVES, NOISE_WINDOW, TrackFlag, TrackStep, TrackerOptions,
};
