//! What one step of the estimator takes and what it reports.

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::model::LinkId;
use crate::spatial::Twist;

/// One control tick's measurements.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// Time (s), increasing from step to step.
    pub t: f64,
    /// Joint positions (`nq`).
    pub q: &'a [f64],
    /// Joint velocities (`nv`).
    pub qd: &'a [f64],
    /// Measured motor torques (`nv`, N m or N), for the momentum observer.
    pub tau: Option<&'a [f64]>,
    /// `H_world,base` of a floating base (identity when `None`).
    pub base_pose: Option<Isometry3<f64>>,
    /// The base's body twist `[v; w]` (floating base only).
    pub base_twist: Option<Twist>,
    /// Contact flags: one per estimator link (in
    /// [`ContactEstimator::links`](super::ContactEstimator::links) order),
    /// or a single flag for the whole robot.
    pub in_contact: Option<&'a [bool]>,
}

impl<'a> StepInput<'a> {
    /// A step with positions and velocities only.
    pub fn new(t: f64, q: &'a [f64], qd: &'a [f64]) -> Self {
        Self {
            t,
            q,
            qd,
            tau: None,
            base_pose: None,
            base_twist: None,
            in_contact: None,
        }
    }

    /// With measured motor torques.
    pub fn with_tau(mut self, tau: &'a [f64]) -> Self {
        self.tau = Some(tau);
        self
    }

    /// With contact flags.
    pub fn with_contact(mut self, in_contact: &'a [bool]) -> Self {
        self.in_contact = Some(in_contact);
        self
    }
}

/// The state of a contact estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimateFlag {
    /// The first estimate of a contact.
    Acquired,
    /// Followed from the previous step.
    Tracked,
    /// The evidence does not separate the estimate from an alternative
    /// (see [`ContactEstimate::alternatives`]).
    Ambiguous,
    /// The contact ended at this step; the estimate is the last one.
    Lost,
}

impl EstimateFlag {
    /// The flag's name in snake case, as the CSV and Python write it.
    pub fn name(self) -> &'static str {
        match self {
            EstimateFlag::Acquired => "acquired",
            EstimateFlag::Tracked => "tracked",
            EstimateFlag::Ambiguous => "ambiguous",
            EstimateFlag::Lost => "lost",
        }
    }
}

/// How many alternatives a [`ContactEstimate`] carries.
pub const MAX_ESTIMATE_ALTERNATIVES: usize = 3;

/// A hypothesis other than the estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateAlternative {
    /// Its link.
    pub link: LinkId,
    /// The point (link frame, m).
    pub point: Vector3<f64>,
    /// The point in the world (m).
    pub point_world: Vector3<f64>,
    /// Its posterior probability among the estimate and the alternatives.
    pub probability: f64,
}

/// One contact at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEstimate {
    /// The link touched.
    pub link: LinkId,
    /// The point (link frame, m).
    pub point: Vector3<f64>,
    /// The point in the world (m).
    pub point_world: Vector3<f64>,
    /// The outward surface normal at the point (link frame).
    pub normal: Vector3<f64>,
    /// The normal in the world.
    pub normal_world: Vector3<f64>,
    /// Covariance (m^2, link frame) of the point under the posterior over
    /// the link's hypotheses, about the estimate.
    pub covariance: Matrix3<f64>,
    /// The square root of the covariance's trace (m).
    pub std: f64,
    /// The contact force on the link (world, N), when torques are given.
    pub force: Option<Vector3<f64>>,
    /// The state.
    pub flag: EstimateFlag,
    /// The estimate's posterior probability among itself and the
    /// alternatives.
    pub probability: f64,
    /// The most probable other hypotheses (other links, or places on this
    /// link farther than the ambiguity distance), most probable first.
    pub alternatives: [Option<EstimateAlternative>; MAX_ESTIMATE_ALTERNATIVES],
}
