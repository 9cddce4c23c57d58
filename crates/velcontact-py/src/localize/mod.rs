//! The localizers' Python classes: Algorithm 1 and its candidates, the
//! baselines, and the series helpers they share.

mod baselines;
mod candidates;
mod series;
mod velocity;

pub use baselines::{MomentumObserver, PositionLocalizer, TorqueLocalizer};
pub use candidates::{Candidates, Cluster};
pub use velocity::VelocityLocalizer;
