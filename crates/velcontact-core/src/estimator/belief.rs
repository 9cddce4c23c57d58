//! One contact's belief: a log-weight per surface sample of the links it
//! covers (a discrete Bayes filter over the hypotheses "the contact is at
//! this sample"), with exponential forgetting and sliding to neighbours.
//!
//! The log-weights are stored lazily, so that a step costs what its active
//! hypotheses cost and not what the links' thousands of samples do. Sample
//! `i` of covered link `k` has log-weight `scale[k] * u[i] + offset[k]`:
//! a hypothesis that is not scored at a step is forgotten and given its
//! link's lowest step log-likelihood `f_k`, `lw <- decay lw + f_k`, the
//! same affine map for every unscored sample of the link, which is applied
//! to `scale[k]` and `offset[k]` alone. `scale[k]` shrinks by `decay` each
//! step and is folded back into `u` when it falls below [`RESCALE_BELOW`].
//!
//! The hypotheses within the active gap of the best are listed per link
//! (`cand`); the others' largest `u` per link bounds them from above, so
//! a link whose bound stays below the gap is not looked at.

use std::ops::Range;

use nalgebra::{Matrix3, Vector3};

use super::types::{ContactEstimate, EstimateFlag};
use crate::spatial::Twist;

/// `scale` is folded into the stored values below this: one pass over the
/// samples every `ln(1e3) / ln(1 / decay)` steps (3,450 at 1 kHz with the
/// default memory) keeps `u` within a factor 1e3 of the log-weights.
const RESCALE_BELOW: f64 = 1e-3;

/// A contact slot: the links it may be on and its belief.
#[derive(Clone, Debug)]
pub(super) struct Belief {
    /// Which estimator links it covers (`links_range` into them).
    pub links: Range<usize>,
    /// Its samples, into the estimator's concatenated face samples.
    pub samples: Range<usize>,
    /// Start of each covered link's samples (local indices), and the end.
    bounds: Vec<usize>,
    /// Stored value per covered sample (log-weight `scale * u + offset`
    /// with its link's).
    u: Vec<f64>,
    /// Per covered link.
    scale: Vec<f64>,
    offset: Vec<f64>,
    /// `1 / scale`, so that setting a scored sample's value multiplies
    /// rather than divides (it is on the hot path).
    inv_scale: Vec<f64>,
    /// Per covered link: the samples whose log-weight is known to be
    /// within reach of the best (scored at the next step), local indices.
    pub cand: Vec<Vec<u32>>,
    /// Whether a sample is in its link's `cand`.
    mark: Vec<bool>,
    /// Per covered link: an upper bound of `u` over its samples not in
    /// `cand`.
    frozen_max: Vec<f64>,
    /// Scratch of the sliding step: the sources' indices and log-weights.
    sources: Vec<(u32, f64)>,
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
    pub last: Option<ContactEstimate>,
    /// The best hypothesis of the step (estimator link index, global
    /// sample index): the point whose force the other slots' torque fits
    /// leave free.
    pub best: Option<(usize, usize)>,
    /// Whether the step's estimate is ambiguous by its posterior alone
    /// (a rival mode, a ridge), before the joint torque fit.
    pub ambiguous: bool,
    /// Until when (s) the estimate stays flagged ambiguous after it last
    /// was: see [`Belief::flag`].
    pub ambiguous_until: f64,
    /// The torque the slot's last estimate explains, `J_c^T f` (nv, N m),
    /// in the joint fit of every active slot.
    pub explained: Vec<f64>,
    /// Since when that torque has been within the detection's release
    /// band (a robot-level slot beside another closes after
    /// `release_time` of it).
    pub quiet_since: Option<f64>,
    /// A robot-level contact on the same link as another, which the other
    /// explains the torque without (to within the model's error).
    pub redundant: bool,
}

impl Belief {
    /// A belief over `samples`, split into covered links at `bounds`
    /// (local indices, starting at 0 and ending at the sample count).
    pub(super) fn new(
        links: Range<usize>,
        samples: Range<usize>,
        bounds: Vec<usize>,
        nv: usize,
    ) -> Self {
        let (nl, ns) = (links.len(), samples.len());
        debug_assert_eq!(bounds.len(), nl + 1);
        debug_assert_eq!(bounds[nl], ns);
        let largest = bounds.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        Self {
            links,
            samples,
            cand: bounds
                .windows(2)
                .map(|w| Vec::with_capacity(w[1] - w[0]))
                .collect(),
            bounds,
            u: vec![0.0; ns],
            scale: vec![1.0; nl],
            offset: vec![0.0; nl],
            inv_scale: vec![1.0; nl],
            mark: vec![false; ns],
            frozen_max: vec![f64::NEG_INFINITY; nl],
            sources: Vec::with_capacity(largest),
            reach: vec![0.0; nl],
            active: false,
            onset: 0.0,
            before: vec![Twist::zero(); nl],
            approach_pending: false,
            top: 0.0,
            cursor: 0,
            last: None,
            best: None,
            ambiguous: false,
            ambiguous_until: f64::NEG_INFINITY,
            explained: vec![0.0; nv],
            quiet_since: None,
            redundant: false,
        }
    }

    /// The local index range of covered link `i`.
    pub(super) fn range(&self, i: usize) -> Range<usize> {
        self.bounds[i]..self.bounds[i + 1]
    }

    /// Every hypothesis at log-weight 0, all of them candidates.
    pub(super) fn clear(&mut self) {
        self.u.fill(0.0);
        self.scale.fill(1.0);
        self.inv_scale.fill(1.0);
        self.offset.fill(0.0);
        self.frozen_max.fill(f64::NEG_INFINITY);
        for i in 0..self.cand.len() {
            let r = self.range(i);
            let c = &mut self.cand[i];
            c.clear();
            c.extend(r.map(|l| l as u32));
        }
        self.mark.fill(true);
    }

    /// The log-weight of local sample `l` of covered link `i`.
    #[inline]
    pub(super) fn value(&self, i: usize, l: usize) -> f64 {
        self.scale[i] * self.u[l] + self.offset[i]
    }

    /// Every covered sample's log-weight, in order.
    pub(super) fn values_into(&self, out: &mut [f64]) {
        for i in 0..self.cand.len() {
            for l in self.range(i) {
                out[l] = self.value(i, l);
            }
        }
    }

    /// Starts covered link `i`'s step: each of its samples not then set by
    /// [`Belief::set`] takes `decay lw + frozen`.
    pub(super) fn forget(&mut self, i: usize, decay: f64, frozen: f64) {
        self.scale[i] *= decay;
        self.inv_scale[i] = 1.0 / self.scale[i];
        self.offset[i] = decay * self.offset[i] + frozen;
    }

    /// Sets the log-weight of local sample `l` of covered link `i`.
    #[inline]
    pub(super) fn set(&mut self, i: usize, l: usize, v: f64) {
        self.u[l] = (v - self.offset[i]) * self.inv_scale[i];
    }

    /// Makes local sample `l` of covered link `i` a candidate.
    #[inline]
    pub(super) fn add_candidate(&mut self, i: usize, l: usize) {
        if !self.mark[l] {
            self.mark[l] = true;
            self.cand[i].push(l as u32);
        }
    }

    /// Whether local sample `l` is a candidate.
    #[inline]
    pub(super) fn is_candidate(&self, l: usize) -> bool {
        self.mark[l]
    }

    /// Keeps as candidates exactly the samples at or above `floor`: drops
    /// those below, and looks among the others of a link only when their
    /// bound reaches it. Folds a link's scale back into its values when
    /// small.
    pub(super) fn prune(&mut self, floor: f64) {
        for i in 0..self.cand.len() {
            if self.scale[i] < RESCALE_BELOW {
                self.rescale(i);
            }
            let (scale, off) = (self.scale[i], self.offset[i]);
            let mut fm = self.frozen_max[i];
            let mut c = std::mem::take(&mut self.cand[i]);
            c.retain(|&l| {
                let u = self.u[l as usize];
                let keep = scale * u + off >= floor;
                if !keep {
                    self.mark[l as usize] = false;
                    fm = fm.max(u);
                }
                keep
            });
            if scale * fm + off >= floor {
                // The bound reaches the floor: look, and make it exact.
                fm = f64::NEG_INFINITY;
                for l in self.range(i) {
                    if self.mark[l] {
                        continue;
                    }
                    let u = self.u[l];
                    if scale * u + off >= floor {
                        self.mark[l] = true;
                        c.push(l as u32);
                    } else {
                        fm = fm.max(u);
                    }
                }
            }
            self.frozen_max[i] = fm;
            self.cand[i] = c;
        }
    }

    /// Covered link `i`'s scale folded into its stored values: `u <- lw`,
    /// `scale = 1`, `offset = 0`.
    fn rescale(&mut self, i: usize) {
        let (s, o) = (self.scale[i], self.offset[i]);
        for l in self.range(i) {
            self.u[l] = s * self.u[l] + o;
        }
        // The affine map is increasing, so the bound maps exactly.
        self.frozen_max[i] = s * self.frozen_max[i] + o;
        self.scale[i] = 1.0;
        self.inv_scale[i] = 1.0;
        self.offset[i] = 0.0;
    }

    /// The weighted mean and covariance (link frame) of covered link `i`'s
    /// candidates within `radius` of `center`, weights `exp(lw - top)`;
    /// `points` indexed by local sample. Hypotheses that are not
    /// candidates (odds below `e^-15` each) are left out.
    pub(super) fn spread(
        &self,
        points: &[Vector3<f64>],
        i: usize,
        center: &Vector3<f64>,
        radius: f64,
        top: f64,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let r2 = radius * radius;
        let (mut w, mut m) = (0.0, Vector3::zeros());
        let mut s = Matrix3::zeros();
        for &l in &self.cand[i] {
            let l = l as usize;
            let p = &points[l];
            let d = p - center;
            if d.norm_squared() <= r2 {
                let wi = (self.value(i, l) - top).exp();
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

    /// One max-product step of the sliding motion model on covered link
    /// `i`: each neighbour of a candidate takes the candidate's log-weight
    /// less `cost` (nats, the link's prior cost of one hop) when that is
    /// larger, and becomes a candidate.
    /// Neighbour lists are local to the link (offset by its start). The
    /// sources are the candidates only: a hypothesis below the active gap
    /// cannot lift one within it, and lifting others below it would only
    /// change odds under `e^-15`.
    pub(super) fn slide(&mut self, i: usize, offsets: &[u32], list: &[u32], cost: f64) {
        let base = self.bounds[i];
        let mut src = std::mem::take(&mut self.sources);
        src.clear();
        src.extend(
            self.cand[i]
                .iter()
                .map(|&l| (l, self.value(i, l as usize) - cost)),
        );
        for &(l, v) in &src {
            let li = l as usize - base;
            for &j in &list[offsets[li] as usize..offsets[li + 1] as usize] {
                let lj = base + j as usize;
                if v > self.value(i, lj) {
                    self.set(i, lj, v);
                    self.add_candidate(i, lj);
                }
            }
        }
        self.sources = src;
    }

    /// The flag of the estimate at step time `t`, ambiguous or not by this
    /// step's evidence. An ambiguity holds for `hold` s (the evidence's
    /// correlation time: steps closer than it are one observation, so no
    /// fewer can resolve it) after it was last seen: a rival that dips
    /// under the ratio for a step is no resolution (on the Panda sliding
    /// across links 7 and 6 in PyBullet, one step at p = 0.91 read
    /// `tracked` between ambiguous ones at 0.95, on the wrong link).
    pub(super) fn flag(&mut self, ambiguous: bool, t: f64, hold: f64) -> EstimateFlag {
        if ambiguous {
            self.ambiguous_until = t + hold;
        }
        if ambiguous || t + super::TIME_SLACK < self.ambiguous_until {
            EstimateFlag::Ambiguous
        } else if self.last.is_none() {
            EstimateFlag::Acquired
        } else {
            EstimateFlag::Tracked
        }
    }
}
