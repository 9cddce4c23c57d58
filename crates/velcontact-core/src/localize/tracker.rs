//! Tracking a contact through time (Sec. IV, the DD Hand experiment).

use nalgebra::Vector3;

use super::velocity::{Candidates, MotionStatus, VelocityLocalizer};
use crate::spatial::Twist;
use crate::{Error, Result};

/// Options of a [`ContactTracker`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerOptions {
    /// In-contact steps during which the contact is acquired afresh each
    /// step (still with the sign test against the twist before contact),
    /// because the first samples flagged as contact may still carry the
    /// motion from before impact. Default 3.
    pub settle_steps: usize,
    /// When step times are known ([`ContactTracker::step_at`],
    /// [`ContactTracker::track_series`] with `t`), the contact is also
    /// re-acquired until this long (s) after first contact. An impact's
    /// transient (the contact compressing, the link bouncing against the
    /// obstacle) lasts tens of milliseconds in soft-contact simulators and
    /// compliant robots, hundreds of samples at kHz rates; an estimate
    /// locked on in it follows the wrong point afterwards. Default 0.03 s.
    pub settle_time: Option<f64>,
    /// The largest jump (m) between steps that is followed; farther
    /// candidates are ignored and the estimate held. Default: 25 sample
    /// spacings.
    pub max_jump: Option<f64>,
    /// Below this fraction of the contact's largest point speed so far the
    /// link counts as paused and the estimate is held. Default 0.02.
    pub pause_fraction: f64,
    /// A second cluster within this factor of the nearest one's distance
    /// makes the step ambiguous. Default 1.5.
    pub ambiguity_ratio: f64,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        Self {
            settle_steps: 3,
            settle_time: Some(0.03),
            max_jump: None,
            pause_fraction: 0.02,
            ambiguity_ratio: 1.5,
        }
    }
}

/// What happened at a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TrackFlag {
    /// Not in contact.
    #[default]
    NoContact,
    /// Acquired at (or re-acquired while settling after) first contact.
    Acquired,
    /// Followed from the previous estimate.
    Tracked,
    /// Held: the link paused (near-zero twist).
    Paused,
    /// Held: no candidate within reach (or none at all).
    Held,
    /// Chosen, but another cluster was about as close (or, at first contact,
    /// several passed the sign test).
    Ambiguous,
}

impl TrackFlag {
    /// The flag's name in snake case, as the CLI's CSV and the Python
    /// bindings write it.
    pub fn name(self) -> &'static str {
        match self {
            TrackFlag::NoContact => "no_contact",
            TrackFlag::Acquired => "acquired",
            TrackFlag::Tracked => "tracked",
            TrackFlag::Paused => "paused",
            TrackFlag::Held => "held",
            TrackFlag::Ambiguous => "ambiguous",
        }
    }
}

/// One step's outcome.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TrackStep {
    /// The estimate (link frame, m), if any.
    pub estimate: Option<Vector3<f64>>,
    /// The normal at the estimate.
    pub normal: Option<Vector3<f64>>,
    /// Number of candidate samples this step.
    pub num_candidates: usize,
    /// Number of clusters this step.
    pub num_clusters: usize,
    /// What happened.
    pub flag: TrackFlag,
}

/// Follows one contact on one link: at first contact eq. 9 picks the
/// branch; afterwards the cluster continuous with the previous estimate is
/// followed, through pauses and soft-contact transients.
#[derive(Clone, Debug)]
pub struct ContactTracker {
    localizer: VelocityLocalizer,
    options: TrackerOptions,
    candidates: Candidates,
    before: Option<Twist>,
    estimate: Option<(Vector3<f64>, Vector3<f64>)>,
    steps_in_contact: usize,
    max_speed: f64,
    contact_start: Option<f64>,
    /// Per cluster of the step: whether it is on a face (scratch).
    face: Vec<bool>,
}

impl ContactTracker {
    /// A tracker over a localizer.
    pub fn new(localizer: VelocityLocalizer, options: TrackerOptions) -> Self {
        Self {
            localizer,
            options,
            candidates: Candidates::default(),
            before: None,
            estimate: None,
            steps_in_contact: 0,
            max_speed: 0.0,
            contact_start: None,
            face: Vec::new(),
        }
    }

    /// The localizer.
    pub fn localizer(&self) -> &VelocityLocalizer {
        &self.localizer
    }

    /// The last step's candidates.
    pub fn candidates(&self) -> &Candidates {
        &self.candidates
    }

    /// Forgets the contact and the twist before it.
    pub fn reset(&mut self) {
        self.before = None;
        self.estimate = None;
        self.steps_in_contact = 0;
        self.max_speed = 0.0;
        self.contact_start = None;
    }

    /// Advances by one sample: the link's body twist and whether it is in
    /// contact.
    pub fn step(&mut self, twist: &Twist, in_contact: bool) -> Result<TrackStep> {
        self.step_with(twist, in_contact, None)
    }

    /// [`ContactTracker::step`] at time `t` (s), which makes
    /// [`TrackerOptions::settle_time`] apply.
    pub fn step_at(&mut self, t: f64, twist: &Twist, in_contact: bool) -> Result<TrackStep> {
        self.step_timed(Some(t), twist, in_contact, None)
    }

    /// [`ContactTracker::step`] with the step's candidates computed by the
    /// caller (`localizer().candidates_into(twist, None, None, ..)`, for
    /// example in parallel over many steps). They are used unless the step
    /// needs eq. 9 (while settling after first contact, with a twist from
    /// before it), in which case the tracker computes its own; the result is the same as
    /// [`ContactTracker::step`]'s. Used candidates are swapped in, not
    /// copied: `precomputed` comes back holding an older buffer, to reuse.
    pub fn step_with(
        &mut self,
        twist: &Twist,
        in_contact: bool,
        precomputed: Option<&mut Candidates>,
    ) -> Result<TrackStep> {
        self.step_timed(None, twist, in_contact, precomputed)
    }

    /// The general step: at time `t` if known, with precomputed candidates
    /// if given (see [`ContactTracker::step_with`]).
    pub fn step_timed(
        &mut self,
        t: Option<f64>,
        twist: &Twist,
        in_contact: bool,
        precomputed: Option<&mut Candidates>,
    ) -> Result<TrackStep> {
        crate::error::check_finite("twist", twist.to_vector().as_slice())?;
        if !in_contact {
            self.before = Some(*twist);
            self.estimate = None;
            self.steps_in_contact = 0;
            self.max_speed = 0.0;
            self.contact_start = None;
            return Ok(TrackStep::default());
        }
        self.steps_in_contact += 1;
        if self.steps_in_contact == 1 {
            self.contact_start = t;
        }
        let in_transient = match (self.options.settle_time, self.contact_start, t) {
            (Some(st), Some(t0), Some(t)) => t - t0 < st,
            _ => false,
        };
        let s = self.localizer.surface();
        let speed = twist.linear.norm() + twist.angular.norm() * s.radius();
        self.max_speed = self.max_speed.max(speed);
        let settling = self.steps_in_contact <= self.options.settle_steps
            || in_transient
            || self.estimate.is_none();
        let before = if settling { self.before } else { None };
        match precomputed {
            Some(c) if before.is_none() => std::mem::swap(&mut self.candidates, c),
            _ => self.localizer.candidates_into(
                twist,
                before.as_ref(),
                None,
                &mut self.candidates,
            )?,
        }
        let mut out = TrackStep {
            num_candidates: self.candidates.indices.len(),
            num_clusters: self.candidates.clusters.len(),
            ..Default::default()
        };
        let paused = self.candidates.status == MotionStatus::ZeroMotion
            || speed < self.options.pause_fraction * self.max_speed;
        let clusters = &self.candidates.clusters;
        let near = 0.5 * s.spacing();
        let on_face = |c: &super::Cluster| {
            !s.points()[s.num_faces()..]
                .iter()
                .any(|e| (e - c.point).norm_squared() <= near * near)
        };
        if paused || self.candidates.status == MotionStatus::TranslationOnly {
            out.flag = if paused {
                TrackFlag::Paused
            } else {
                TrackFlag::Held
            };
        } else if settling {
            // First contact: among clusters passing eq. 9, prefer the one
            // approaching fastest before contact (or, with no twist before,
            // the one nearest the previous estimate, or the largest).
            //
            // Clusters on faces come first: an edge or corner is a
            // candidate whenever *some* normal of its cone is perpendicular
            // to its velocity, which half of all motions satisfy in the
            // plane, so its being a candidate is weak evidence; a face point
            // is one only where its single normal is.
            let score = |c: &super::Cluster| match (&self.before, &self.estimate) {
                (Some(b), _) => c.normal.dot(&b.point_velocity(&c.point)),
                (None, Some((p, _))) => -(c.point - p).norm(),
                (None, None) => c.size as f64,
            };
            // Each cluster's side once, not at every comparison.
            self.face.clear();
            self.face.extend(clusters.iter().map(on_face));
            let face = &self.face;
            if let Some((_, best)) = clusters.iter().enumerate().max_by(|(i, a), (j, b)| {
                face[*i].cmp(&face[*j]).then(score(a).total_cmp(&score(b)))
            }) {
                self.estimate = Some((best.point, best.normal));
                out.flag = if clusters.len() > 1 {
                    TrackFlag::Ambiguous
                } else {
                    TrackFlag::Acquired
                };
            } else {
                out.flag = TrackFlag::Held;
            }
        } else if let Some((prev, _)) = self.estimate {
            let reach = self.options.max_jump.unwrap_or(25.0 * s.spacing());
            let (mut best, mut second) = ((f64::INFINITY, usize::MAX), f64::INFINITY);
            for (k, c) in clusters.iter().enumerate() {
                let dist = (c.point - prev).norm();
                if dist < best.0 {
                    second = best.0;
                    best = (dist, k);
                } else if dist < second {
                    second = dist;
                }
            }
            if best.1 != usize::MAX && best.0 <= reach {
                // An edge or corner cluster yields to a face cluster within
                // reach (weak evidence, as at acquisition).
                if !on_face(&clusters[best.1]) {
                    if let Some((k, d)) = clusters
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| on_face(c))
                        .map(|(k, c)| (k, (c.point - prev).norm()))
                        .filter(|(_, d)| *d <= reach)
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                    {
                        best = (d, k);
                    }
                }
                let c = &clusters[best.1];
                self.estimate = Some((c.point, c.normal));
                out.flag = if second <= reach
                    && second <= self.options.ambiguity_ratio * best.0.max(0.5 * s.spacing())
                {
                    TrackFlag::Ambiguous
                } else {
                    TrackFlag::Tracked
                };
            } else {
                out.flag = TrackFlag::Held;
            }
        }
        if let Some((p, n)) = self.estimate {
            out.estimate = Some(p);
            out.normal = Some(n);
        }
        Ok(out)
    }

    /// Runs the tracker over a series: `twists` (one per step), `in_contact`
    /// flags, and optional sample times `t` (s, increasing; a gap longer than
    /// five median steps ends the contact). Starts from a reset state.
    pub fn track_series(
        &mut self,
        twists: &[Twist],
        in_contact: &[bool],
        t: Option<&[f64]>,
    ) -> Result<Vec<TrackStep>> {
        if in_contact.len() != twists.len() {
            return Err(Error::dim(
                "in_contact",
                format!("{} flags, one per twist", twists.len()),
                in_contact.len(),
            ));
        }
        let mut gap = f64::INFINITY;
        if let Some(t) = t {
            if t.len() != twists.len() {
                return Err(Error::dim(
                    "t",
                    format!("{} times, one per twist", twists.len()),
                    t.len(),
                ));
            }
            crate::error::check_times("t", t)?;
            let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            if !dts.is_empty() {
                dts.sort_by(f64::total_cmp);
                gap = 5.0 * dts[dts.len() / 2];
            }
        }
        self.reset();
        let mut out = Vec::with_capacity(twists.len());
        for i in 0..twists.len() {
            if let Some(t) = t {
                if i > 0 && t[i] - t[i - 1] > gap {
                    self.reset();
                }
            }
            let ti = t.map(|t| t[i]);
            out.push(
                self.step_timed(ti, &twists[i], in_contact[i], None)
                    .map_err(|e| match e {
                        Error::NonFinite { index, value, .. } => Error::NonFinite {
                            what: format!("twists[{i}]"),
                            index,
                            value,
                        },
                        e => e,
                    })?,
            );
        }
        Ok(out)
    }
}
