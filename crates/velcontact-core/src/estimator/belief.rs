//! One contact's belief: a log-weight per surface sample of the links it
//! covers (a discrete Bayes filter over the hypotheses "the contact is at
//! this sample"), with exponential forgetting and sliding to neighbours.

use std::ops::Range;

use nalgebra::{Matrix3, Vector3};

use super::types::{ContactEstimate, EstimateFlag};
use crate::spatial::Twist;

/// The moving cost (nats) of a hypothesis that slides to a neighbouring
/// sample: the prior odds of sliding against staying at one spacing of
/// travel.
pub(super) const SLIDE_COST: f64 = std::f64::consts::LN_2;

/// A contact slot: the links it may be on and its belief.
#[derive(Clone, Debug)]
pub(super) struct Belief {
    /// Which estimator links it covers (`links_range` into them).
    pub links: Range<usize>,
    /// Its samples, into the estimator's concatenated face samples.
    pub samples: Range<usize>,
    /// Log-weight per covered sample.
    pub lw: Vec<f64>,
    /// Scratch of the sliding step.
    pub scratch: Vec<f64>,
    /// Travel (m) since the last slide, per covered link.
    pub reach: Vec<f64>,
    pub active: bool,
    pub onset: f64,
    /// The twists of the covered links at the approach (eq. 9), applied
    /// once when the contact has settled.
    pub before: Vec<Twist>,
    pub approach_pending: bool,
    /// The best log-weight at the last step (the active set's reference).
    pub top: f64,
    /// Start of the slice of inactive hypotheses scored at the next step.
    pub cursor: usize,
    /// Share of the external torque the estimate leaves unexplained,
    /// averaged over the memory.
    pub misfit: f64,
    pub last: Option<ContactEstimate>,
    /// The torque the slot's last estimate explains, `J_c^T f` (nv), which
    /// the other slots' torque fits subtract.
    pub explained: Vec<f64>,
}

impl Belief {
    pub(super) fn new(links: Range<usize>, samples: Range<usize>, nv: usize) -> Self {
        let (nl, ns) = (links.len(), samples.len());
        Self {
            links,
            samples,
            lw: vec![0.0; ns],
            scratch: vec![0.0; ns],
            reach: vec![0.0; nl],
            active: false,
            onset: 0.0,
            before: vec![Twist::zero(); nl],
            approach_pending: false,
            top: 0.0,
            cursor: 0,
            misfit: 0.0,
            last: None,
            explained: vec![0.0; nv],
        }
    }

    /// The covariance (link frame) and weighted mean of the samples of
    /// `range` (local indices) within `radius` of `center`, weights
    /// `exp(lw - top)`.
    pub(super) fn spread(
        &self,
        points: &[Vector3<f64>],
        range: Range<usize>,
        center: &Vector3<f64>,
        radius: f64,
        top: f64,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let r2 = radius * radius;
        let (mut w, mut m) = (0.0, Vector3::zeros());
        let mut s = Matrix3::zeros();
        for i in range {
            let p = &points[i];
            let d = p - center;
            if d.norm_squared() <= r2 {
                let wi = (self.lw[i] - top).exp();
                w += wi;
                m += p * wi;
                s += d * d.transpose() * wi;
            }
        }
        if w <= 0.0 {
            return (*center, Matrix3::zeros());
        }
        let mean = m / w;
        let dm = mean - center;
        (mean, s / w - dm * dm.transpose())
    }

    /// Lets each covered sample take over a neighbour's log-weight less
    /// [`SLIDE_COST`] when that is larger (a max-product step of the
    /// sliding motion model), over the local range `range` with neighbour
    /// lists in local indices offset by `base`.
    pub(super) fn slide(
        &mut self,
        range: Range<usize>,
        offsets: &[u32],
        list: &[u32],
        base: usize,
    ) {
        self.scratch[range.clone()].copy_from_slice(&self.lw[range.clone()]);
        for i in range {
            let li = i - base;
            let mut best = self.scratch[i];
            for &j in &list[offsets[li] as usize..offsets[li + 1] as usize] {
                let v = self.scratch[base + j as usize] - SLIDE_COST;
                if v > best {
                    best = v;
                }
            }
            self.lw[i] = best;
        }
    }

    /// The flag of the estimate at this step.
    pub(super) fn flag(&self, ambiguous: bool) -> EstimateFlag {
        if ambiguous {
            EstimateFlag::Ambiguous
        } else if self.last.is_none() {
            EstimateFlag::Acquired
        } else {
            EstimateFlag::Tracked
        }
    }
}
