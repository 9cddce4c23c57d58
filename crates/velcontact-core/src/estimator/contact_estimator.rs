//! [`ContactEstimator`]: the model, the links' surfaces, and one step.

use nalgebra::{Matrix6, Matrix6xX, Vector3, Vector6};

use super::TIME_SLACK;
use super::belief::Belief;
use super::detect::Detector;
use super::evidence::{LinkEvidence, MAX_JOINT, Mixture, Mixtures, TorqueFit, fit_jointly};
use super::history::History;
use super::options::{Detection, EstimatorOptions};
use super::types::{
    ContactEstimate, EstimateAlternative, EstimateFlag, MAX_ESTIMATE_ALTERNATIVES, StepInput,
};
use crate::dynamics::MomentumObserver;
use crate::geometry::{SamplingOptions, Surface};
use crate::kinematics::{Data, ReferenceFrame};
use crate::model::{LinkId, Model};
use crate::spatial::{Twist, transform_twist_inverse};
use crate::{Error, Result};

/// The torque density's outlier level (nats below a perfect fit): a
/// residual beyond five standard deviations is as likely as any other.
const TORQUE_FLOOR: f64 = -12.5;

/// How far (in observer time constants) the effort detection's onset may
/// lead the detection itself.
const ONSET_LEAD: f64 = 5.0;

/// A link whose best wrench leaves this whitened squared residual is at
/// the torque density's floor to within `e^-10` of it at every sample.
const TORQUE_SKIP: f64 = -2.0 * TORQUE_FLOOR + 20.0;

/// Hypotheses more than this many nats below the best (posterior odds
/// below e^-15, beyond the alternatives reported) are not scored at every
/// step.
const ACTIVE_GAP: f64 = 15.0;

/// Modes more than this many nats below the best (posterior odds below
/// e^-12) are not reported as alternatives.
const ALTERNATIVE_RANGE: f64 = 12.0;

/// Every hypothesis outside the active set is looked at again at least
/// this often (s), so a contact that moves far is found again.
const REFRESH_TIME: f64 = 0.2;

/// Which links may be touched, where, and how hard, one control tick at a
/// time (see the [module docs](super)).
#[derive(Clone, Debug)]
pub struct ContactEstimator {
    model: Model,
    opts: EstimatorOptions,
    /// The detection in effect: `opts.detect`, with `Auto` chosen at the
    /// first step.
    detect: Detection,
    links: Vec<LinkId>,
    surfaces: Vec<Surface>,
    /// Start of each link's face samples in the concatenated arrays, and
    /// the total at the end.
    starts: Vec<usize>,
    /// Concatenated face samples (link frames), their normals and rows.
    points: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    /// Face-only neighbour lists per link (CSR, local indices).
    neighbors: Vec<(Vec<u32>, Vec<u32>)>,
    /// Per link, the sliding cost (nats) of one hop (see [`slide_cost`]).
    slide_cost: Vec<f64>,
    /// `support[k * nv + j]`: joint `j` lies between link `k` and the root.
    support: Vec<bool>,
    data: Data,
    observer: Option<MomentumObserver>,
    detector: Detector,
    ws: Workspace,
    /// Slots `0..pool`: the robot-level contacts (one or more, see
    /// [`EstimatorOptions::max_contacts`]); slot `pool + k`: link `k`'s
    /// own flag.
    slots: Vec<Belief>,
    pool: usize,
    /// The share of the external torque the active slots' joint fit
    /// leaves unexplained, averaged over the memory (0 when contact
    /// begins).
    misfit: f64,
    /// The same share averaged over the evidence's correlation time: a
    /// new contact shows in it before the others' estimates move to
    /// absorb its torque.
    misfit_fast: f64,
    /// When the last robot-level contact beside another was opened.
    last_open: f64,
    out: Vec<ContactEstimate>,
    last_t: Option<f64>,
}

/// Per-step scratch, sized at construction.
#[derive(Clone, Debug)]
struct Workspace {
    jac: Vec<Matrix6xX<f64>>,
    twists: Vec<Twist>,
    vmax: Vec<f64>,
    poses: Vec<nalgebra::Isometry3<f64>>,
    /// The observer's residual less its calibrated offset (N m).
    residual: Vec<f64>,
    /// Per joint, `1 / sigma_j`: the whitening of torques and Jacobian
    /// columns (noise floor and model error together).
    scale: Vec<f64>,
    /// The whitened residual, and a slot's: less the other slots' share.
    tw: Vec<f64>,
    ptw: Vec<f64>,
    /// The joint fit: per reported contact, its whitened point-force and
    /// wrench columns (`nv` each), its link's Gram matrix, and its force
    /// (link frame, N).
    cols: Vec<Vector3<f64>>,
    bcols: Vec<Vector6<f64>>,
    gram: Vec<Matrix6<f64>>,
    /// Each reported contact's sample point and normal (link frame).
    contact: Vec<(Vector3<f64>, Vector3<f64>)>,
    forces: Vec<Vector3<f64>>,
    /// The joint fit's normal equations (scratch).
    normal: Vec<f64>,
    /// The torque the joint fit leaves (N m).
    left: Vec<f64>,
    /// The older robot-level contacts' estimates (link, sample point) a
    /// newer one is not scored near.
    excl: Vec<(usize, Vector3<f64>)>,
    /// The step's estimates from active slots: (slot, index in `out`,
    /// link, sample of its best hypothesis).
    reported: Vec<(usize, usize, usize, usize)>,
    fits: Vec<TorqueFit>,
    /// Whitened squared torque beyond each link's support.
    beyond: Vec<f64>,
    /// Per link, the smallest whitened squared residual of any wrench.
    wrench_floor: Vec<f64>,
    /// The step's scoring constants of each of a slot's links (by the
    /// link's index in the slot).
    evidence: Vec<LinkEvidence>,
    /// Twist history for eq. 9: times, and `links` twists per time.
    history: History<Twist>,
    flags: Vec<bool>,
}

impl ContactEstimator {
    /// An estimator over `links` (default: every link with collision
    /// geometry that moves with a joint), each sampled at the default
    /// spacing.
    pub fn new(model: &Model, links: Option<&[LinkId]>, opts: EstimatorOptions) -> Result<Self> {
        let ids: Vec<LinkId> = match links {
            Some(l) => l.to_vec(),
            None => Self::default_links(model),
        };
        let mut surfaces = Vec::with_capacity(ids.len());
        for &l in &ids {
            surfaces.push(Surface::from_link(model, l, &SamplingOptions::default())?);
        }
        Self::with_surfaces(model, ids.into_iter().zip(surfaces).collect(), opts)
    }

    /// Every link with collision geometry on a body a joint moves (links
    /// fixed to a fixed base can neither move nor load a joint).
    pub fn default_links(model: &Model) -> Vec<LinkId> {
        model
            .links()
            .iter()
            .enumerate()
            .filter(|(_, l)| !l.collisions.is_empty() && (l.body != 0 || model.is_floating_base()))
            .map(|(i, _)| LinkId(i))
            .collect()
    }

    /// An estimator over the given link surfaces (link frames).
    pub fn with_surfaces(
        model: &Model,
        links: Vec<(LinkId, Surface)>,
        opts: EstimatorOptions,
    ) -> Result<Self> {
        opts.validate()?;
        if links.is_empty() {
            return Err(Error::invalid(
                "links",
                "at least one link with collision geometry",
                "none",
            ));
        }
        let nv = model.nv();
        if opts.detect == Detection::Effort && model.is_floating_base() {
            return Err(Error::invalid(
                "detect",
                "flags or always for a floating base (effort detection needs the \
                 fixed-base momentum observer)",
                "effort",
            ));
        }
        let mut ids = Vec::with_capacity(links.len());
        let mut surfaces = Vec::with_capacity(links.len());
        let (mut starts, mut points, mut normals, mut neighbors) =
            (vec![0usize], Vec::new(), Vec::new(), Vec::new());
        let mut slide_costs = Vec::with_capacity(links.len());
        for (l, s) in links {
            if l.index() >= model.links().len() {
                return Err(Error::invalid("links", "links of the model", l.index()));
            }
            if ids.contains(&l) {
                return Err(Error::invalid(
                    "links",
                    "each link once",
                    &model.link(l).name,
                ));
            }
            let nf = s.num_faces();
            if nf == 0 {
                return Err(Error::invalid(
                    "links",
                    "links whose surfaces have face samples",
                    format!("none on {}", model.link(l).name),
                ));
            }
            points.extend_from_slice(&s.points()[..nf]);
            normals.extend_from_slice(&s.normals()[..nf]);
            let (off, list) = s.neighbors();
            let (mut o2, mut l2) = (vec![0u32], Vec::new());
            for i in 0..nf {
                for &j in &list[off[i] as usize..off[i + 1] as usize] {
                    if (j as usize) < nf && j as usize != i {
                        l2.push(j);
                    }
                }
                o2.push(l2.len() as u32);
            }
            neighbors.push((o2, l2));
            slide_costs.push(slide_cost(&s));
            starts.push(points.len());
            ids.push(l);
            surfaces.push(s);
        }
        let mut data = Data::new(model);
        // The support: a joint's column of a link's Jacobian is nonzero at
        // every configuration exactly when the joint moves the link.
        let q0 = vec![0.0; model.nq()];
        crate::kinematics::forward_kinematics(model, &mut data, &q0, None)?;
        let mut support = vec![false; ids.len() * nv];
        for (k, &l) in ids.iter().enumerate() {
            crate::kinematics::fill_jacobian(model, &mut data, l, ReferenceFrame::Local);
            for j in 0..nv {
                support[k * nv + j] = data.jacobian.column(j).amax() > 0.0;
            }
        }
        let observer = if model.is_floating_base() {
            None
        } else {
            Some(MomentumObserver::new(model, opts.observer_gain)?)
        };
        let nl = ids.len();
        let total = points.len();
        let pool = opts.max_contacts;
        let mut slots: Vec<Belief> = (0..pool)
            .map(|_| Belief::new(0..nl, 0..total, starts.clone(), nv))
            .collect();
        for k in 0..nl {
            let n = starts[k + 1] - starts[k];
            slots.push(Belief::new(
                k..k + 1,
                starts[k]..starts[k + 1],
                vec![0, n],
                nv,
            ));
        }
        let ws = Workspace {
            jac: vec![Matrix6xX::zeros(nv); nl],
            twists: vec![Twist::zero(); nl],
            vmax: vec![0.0; nl],
            poses: vec![nalgebra::Isometry3::identity(); nl],
            residual: vec![0.0; nv],
            scale: vec![1.0; nv],
            tw: vec![0.0; nv],
            ptw: vec![0.0; nv],
            cols: vec![Vector3::zeros(); (pool + nl) * nv],
            bcols: vec![Vector6::zeros(); (pool + nl) * nv],
            gram: vec![Matrix6::zeros(); pool + nl],
            contact: vec![(Vector3::zeros(), Vector3::zeros()); pool + nl],
            forces: vec![Vector3::zeros(); pool + nl],
            normal: vec![0.0; (3 * (pool + nl).min(MAX_JOINT)).pow(2)],
            left: vec![0.0; nv],
            reported: Vec::with_capacity(pool + nl),
            excl: Vec::with_capacity(pool),
            fits: vec![TorqueFit::default(); nl],
            beyond: vec![0.0; nl],
            wrench_floor: vec![0.0; nl],
            evidence: vec![LinkEvidence::default(); nl],
            history: History::default(),
            flags: vec![false; nl + pool],
        };
        Ok(Self {
            detector: Detector::new(nv, &opts)?,
            model: model.clone(),
            detect: opts.detect,
            opts,
            links: ids,
            surfaces,
            starts,
            points,
            normals,
            neighbors,
            slide_cost: slide_costs,
            support,
            data,
            observer,
            ws,
            slots,
            pool,
            misfit: 0.0,
            misfit_fast: 0.0,
            last_open: f64::NEG_INFINITY,
            out: Vec::with_capacity(nl + pool),
            last_t: None,
        })
    }

    /// The links, in the order of per-link flags.
    pub fn links(&self) -> &[LinkId] {
        &self.links
    }

    /// The link surfaces, in [`ContactEstimator::links`] order.
    pub fn surfaces(&self) -> &[Surface] {
        &self.surfaces
    }

    /// The options.
    pub fn options(&self) -> &EstimatorOptions {
        &self.opts
    }

    /// The detection in effect: the options', with [`Detection::Auto`]
    /// chosen at the first step (and `Auto` again after a reset).
    pub fn detection(&self) -> Detection {
        self.detect
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The robot-level contact's log-weights (unnormalized log posterior),
    /// one per face sample of every link, in [`ContactEstimator::links`]
    /// order: link `k`'s are `log_weights()[sample_range(k)]`, at
    /// `surfaces()[k].points()[..num_faces]`. Stale outside contact. A
    /// copy, since the filter stores them lazily (for inspection, not the
    /// control loop: it allocates).
    pub fn log_weights(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.points.len()];
        self.slots[0].values_into(&mut out);
        out
    }

    /// The range of link `k`'s samples in [`ContactEstimator::log_weights`].
    pub fn sample_range(&self, k: usize) -> std::ops::Range<usize> {
        self.starts[k]..self.starts[k + 1]
    }

    /// Whether the torque band of effort detection is calibrated.
    pub fn calibrated(&self) -> bool {
        self.detector.calibrated()
    }

    /// The efforts' timing fitted in contact-free motion: the share `s` of
    /// the observer's half-step error the residual carried (1: efforts
    /// measured at their sample, as a torque sensor reads; -1: commanded
    /// from it, as a simulator logs; 0: in between) and its standard
    /// error, infinite before any contact-free motion was seen.
    pub fn effort_timing(&self) -> (f64, f64) {
        self.detector.timing_fit()
    }

    /// Whether effort detection found its calibrated offset to be a
    /// contact the log began in (the offset went away, leaving the torque
    /// the model explains with no contact) and dropped it. That contact,
    /// absorbed by the calibration, was not reported.
    pub fn started_in_contact(&self) -> bool {
        self.detector.rebased()
    }

    /// Forgets every contact, the observer and the calibration.
    pub fn reset(&mut self) {
        if let Some(o) = &mut self.observer {
            o.reset();
        }
        self.detector.reset(&self.opts);
        self.detect = self.opts.detect;
        self.detector.set_mode(self.detect);
        for s in &mut self.slots {
            s.active = false;
            s.last = None;
            s.best = None;
            s.quiet_since = None;
            s.explained.fill(0.0);
        }
        self.misfit = 0.0;
        self.misfit_fast = 0.0;
        self.last_open = f64::NEG_INFINITY;
        self.ws.left.fill(0.0);
        self.ws.history.clear();
        self.out.clear();
        self.last_t = None;
    }

    /// One control tick: the contacts at `input.t`, robot-level first, then
    /// per-link flagged ones in link order; an ended contact reports once
    /// more with [`EstimateFlag::Lost`]. Allocation-free after the first
    /// steps.
    pub fn step(&mut self, input: &StepInput<'_>) -> Result<&[ContactEstimate]> {
        self.check(input)?;
        if self.detect == Detection::Auto {
            self.detect = self.choose_detection(input)?;
            self.detector.set_mode(self.detect);
        }
        let dt = self
            .last_t
            .map_or(self.opts.correlation_time, |t0| input.t - t0);
        self.kinematics(input);
        let have_tau = self.torques(input)?;
        // The robot-level flag and the per-link ones.
        let nl = self.links.len();
        let mut per_link = false;
        let robot_flag = match input.in_contact {
            None => None,
            Some(f) if f.len() == 1 => Some(f[0]),
            Some(f) => {
                per_link = true;
                Some(f.iter().any(|&x| x))
            }
        };
        let on = self.detector.update(
            &self.opts,
            input.t,
            input
                .tau
                .filter(|_| have_tau)
                .map(|tau| (&mut self.ws.residual[..], tau)),
            robot_flag,
        )?;
        if have_tau {
            let off = self.detector.offset();
            if self.detector.calibrated() {
                for (r, o) in self.ws.residual.iter_mut().zip(off) {
                    *r -= o;
                }
            }
        }
        let robot = on && !(per_link && self.detect == Detection::Flags);
        self.pool_flags(robot, input.t, have_tau);
        let pool = self.pool;
        for k in 0..nl {
            self.ws.flags[pool + k] = per_link
                && self.detect == Detection::Flags
                && input.in_contact.is_some_and(|f| f[k]);
        }
        self.out.clear();
        self.ws.reported.clear();
        if have_tau {
            self.whiten();
        }
        let w = (dt / self.opts.correlation_time).min(1.0);
        for s in 0..self.slots.len() {
            let active = self.ws.flags[s];
            if !active {
                let slot = &mut self.slots[s];
                if slot.active {
                    slot.active = false;
                    slot.best = None;
                    slot.quiet_since = None;
                    slot.explained.fill(0.0);
                    if let Some(mut last) = slot.last.take() {
                        last.flag = EstimateFlag::Lost;
                        self.out.push(last);
                    }
                }
                continue;
            }
            if !self.slots[s].active {
                self.start(s, input.t);
            }
            self.update(s, input.t, dt, w, have_tau);
            let (est, k, gi) = self.summarize(s);
            let slot = &mut self.slots[s];
            slot.prune(slot.top - ACTIVE_GAP);
            self.ws.reported.push((s, self.out.len(), k, gi));
            self.out.push(est);
        }
        self.joint_fit(have_tau, dt, input.t);
        self.remember(input.t);
        self.last_t = Some(input.t);
        Ok(&self.out)
    }

    /// Steps through a whole series; one vector of contacts per step.
    pub fn run<'a>(
        &mut self,
        inputs: impl IntoIterator<Item = StepInput<'a>>,
    ) -> Result<Vec<Vec<ContactEstimate>>> {
        inputs
            .into_iter()
            .map(|i| self.step(&i).map(|e| e.to_vec()))
            .collect()
    }

    /// [`Detection::Auto`]'s choice from the first step: its flags, else
    /// its torques (fixed base).
    fn choose_detection(&self, input: &StepInput<'_>) -> Result<Detection> {
        if input.in_contact.is_some() {
            Ok(Detection::Flags)
        } else if input.tau.is_some() && self.observer.is_some() {
            Ok(Detection::Effort)
        } else {
            let what = if self.observer.is_some() {
                "contact flags (in_contact) or motor torques (tau) at the first step, or detect=always for a probe held against the world (a contact at every step)"
            } else {
                "contact flags (in_contact) at the first step (a floating base has no momentum observer), or detect=always for a probe held against the world"
            };
            Err(Error::invalid(
                "detect",
                what,
                "auto, and a step with neither",
            ))
        }
    }

    fn check(&self, input: &StepInput<'_>) -> Result<()> {
        self.model.check_q("q", input.q)?;
        crate::error::check_len("qd", input.qd, self.model.nv())?;
        crate::error::check_finite("qd", input.qd)?;
        if let Some(tau) = input.tau {
            crate::error::check_len("tau", tau, self.model.nv())?;
            crate::error::check_finite("tau", tau)?;
        }
        if !input.t.is_finite() || self.last_t.is_some_and(|t0| input.t <= t0) {
            return Err(Error::invalid(
                "t",
                format!("a time after {}", self.last_t.unwrap_or(f64::NEG_INFINITY)),
                input.t,
            ));
        }
        if let Some(f) = input.in_contact {
            let nl = self.links.len();
            if f.len() != 1 && f.len() != nl {
                return Err(Error::dim(
                    "in_contact",
                    format!("1 flag for the robot or {nl}, one per estimator link"),
                    f.len(),
                ));
            }
        }
        if input.base_twist.is_some() && !self.model.is_floating_base() {
            return Err(Error::invalid(
                "base_twist",
                "None for a fixed-base model",
                "a twist",
            ));
        }
        Ok(())
    }

    /// Forward kinematics, every link's LOCAL Jacobian and body twist.
    fn kinematics(&mut self, input: &StepInput<'_>) {
        crate::kinematics::forward_kinematics_unchecked(
            &self.model,
            &mut self.data,
            input.q,
            input.base_pose.as_ref(),
        );
        let qd = nalgebra::DVectorView::from_slice(input.qd, input.qd.len());
        for (k, &l) in self.links.iter().enumerate() {
            crate::kinematics::fill_jacobian(&self.model, &mut self.data, l, ReferenceFrame::Local);
            self.ws.jac[k].copy_from(&self.data.jacobian);
            let jv: Vector6<f64> = &self.data.jacobian * qd;
            let mut t = Twist::from_vector(&jv);
            if let Some(vb) = &input.base_twist {
                let h_bl = self.data.link_pose_in_base(&self.model, l);
                t = t + transform_twist_inverse(&h_bl, vb);
            }
            self.ws.twists[k] = t;
            self.ws.vmax[k] = t.linear.norm() + t.angular.norm() * self.surfaces[k].radius();
            self.ws.poses[k] = self.data.link_pose(&self.model, l);
        }
    }

    /// The observer's raw residual, when torques are given; the step less
    /// its calibrated offset once the detector has seen it (the detector
    /// calibrates on the raw residual).
    fn torques(&mut self, input: &StepInput<'_>) -> Result<bool> {
        let (Some(tau), Some(obs)) = (input.tau, self.observer.as_mut()) else {
            return Ok(false);
        };
        let r = obs.update(&self.model, input.t, input.q, input.qd, tau)?;
        self.ws.residual.copy_from_slice(r);
        Ok(true)
    }

    fn remember(&mut self, t: f64) {
        let ws = &mut self.ws;
        ws.history.push(t, &ws.twists);
        // Keep the newest entry at or before t - lookback - ONSET_LEAD,
        // and all after: the approach is looked up from the estimated
        // onset, up to ONSET_LEAD before the detection.
        let keep = self.opts.lookback + ONSET_LEAD / self.opts.observer_gain;
        ws.history.keep_from(t - keep, ws.twists.len());
    }

    fn start(&mut self, s: usize, t: f64) {
        // A contact that opens beside others (a second robot-level one
        // found from the torque the first leaves) began at an unknown
        // time: it has no approach to test, and the torque's misfit so far
        // still counts.
        let alone = !self.slots.iter().any(|o| o.active && o.onset < t);
        if alone {
            self.misfit = 0.0;
            self.misfit_fast = 0.0;
        }
        let slot = &mut self.slots[s];
        slot.active = true;
        slot.onset = t;
        slot.last = None;
        slot.best = None;
        slot.quiet_since = None;
        slot.redundant = false;
        slot.ambiguous_until = f64::NEG_INFINITY;
        slot.clear();
        slot.top = 0.0;
        slot.cursor = 0;
        slot.reach.fill(0.0);
        slot.approach_pending = alone && self.opts.evidence.velocity && !self.ws.history.is_empty();
        // The approach is the twist `lookback` before the onset: the
        // detection's, or with effort detection the torque's, which leads
        // the detection by up to ONSET_LEAD observer time constants (9 ms
        // after a servo's torque jump widened the band).
        let onset = if self.detect == Detection::Effort {
            let lead = ONSET_LEAD / self.opts.observer_gain;
            self.detector.rise_since().unwrap_or(t).clamp(t - lead, t)
        } else {
            t
        };
        let target = onset - self.opts.lookback;
        let nl = self.ws.twists.len();
        let at = self.ws.history.index_at(target);
        for (i, k) in slot.links.clone().enumerate() {
            // Link k's twist is the k-th of each entry.
            slot.before[i] = self.ws.history.get(at, k, nl).unwrap_or_else(Twist::zero);
        }
    }

    /// Adds the step's evidence to slot `s` and lets its contact slide.
    fn update(&mut self, s: usize, t: f64, dt: f64, w: f64, have_tau: bool) {
        let nv = self.model.nv();
        let opts = &self.opts;
        let use_tau = have_tau && (opts.evidence.torque || opts.evidence.support);
        if use_tau {
            // The slot's torque: the residual less what the other active
            // slots' contacts explain in the last joint fit (each force
            // in its cone, so a contact the others misplace cannot take
            // a pulling force's share).
            let ws = &mut self.ws;
            ws.ptw.copy_from_slice(&ws.tw);
            for (o, other) in self.slots.iter().enumerate() {
                if o != s && other.active {
                    for j in 0..nv {
                        ws.ptw[j] -= other.explained[j] * ws.scale[j];
                    }
                }
            }
            for k in self.slots[s].links.clone() {
                let (mut sv, mut g) = (Vector6::zeros(), Matrix6::zeros());
                let (mut t2, mut beyond) = (0.0, 0.0);
                let jac = &ws.jac[k];
                for j in 0..nv {
                    let tw = ws.ptw[j];
                    if !self.support[k * nv + j] {
                        beyond += tw * tw;
                        continue;
                    }
                    t2 += tw * tw;
                    let col: Vector6<f64> = jac.column(j) * ws.scale[j];
                    sv += col * tw;
                    g += col * col.transpose();
                }
                ws.fits[k] = TorqueFit { s: sv, g, t2 };
                ws.beyond[k] = beyond;
                // The best any wrench on the link can do, a lower bound on
                // every point force's residual: t2 - s^T G^-1 s.
                let reg = g + Matrix6::identity() * (1e-9 * g.trace().max(1e-300));
                ws.wrench_floor[k] = reg
                    .cholesky()
                    .map_or(0.0, |c| (t2 - sv.dot(&c.solve(&sv))).max(0.0));
            }
        }
        // Two contacts within the ambiguity distance on one link are one:
        // a robot-level contact opened beside older ones is not scored
        // near their estimates (else the one with the weaker evidence
        // copies the other's).
        self.ws.excl.clear();
        for e in older_estimates(&self.slots, self.pool, s, &self.points) {
            self.ws.excl.push(e);
        }
        let far2 = opts.ambiguity_distance.powi(2);
        let slot = &mut self.slots[s];
        let decay = (-dt / opts.memory).exp();
        let settled = t - slot.onset + TIME_SLACK >= opts.settle_time;
        let approach = settled && slot.approach_pending;
        if approach {
            slot.approach_pending = false;
        }
        let eps = opts.outlier;
        let mu = opts.friction;
        let mix = Mixtures {
            torque: Mixture::new(eps, TORQUE_FLOOR),
            velocity: Mixture::new(eps, 0.0),
        };
        // The active set: hypotheses within ACTIVE_GAP nats of the last
        // step's best (the slot's candidates) are scored; the others take
        // the lowest step log-likelihood. A slice of them is looked at in
        // turn, each every REFRESH_TIME, and one whose step log-likelihood
        // is at least the best candidate's is readmitted. At the approach,
        // and after a gap so long that forgetting could lift a hypothesis
        // outside the set to within ALTERNATIVE_RANGE of the best, every
        // hypothesis is scored.
        let ns = slot.samples.len();
        let refresh_len = ((ns as f64 * dt / REFRESH_TIME).ceil() as usize).clamp(1, ns);
        let every = approach || decay * ACTIVE_GAP < ALTERNATIVE_RANGE;
        let base = slot.samples.start;
        // The candidates, link by link; the best's log-weight and step
        // log-likelihood.
        let mut best = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (i, k) in slot.links.clone().enumerate() {
            let (a, b) = (self.starts[k], self.starts[k + 1]);
            if every {
                for l in a - base..b - base {
                    slot.add_candidate(i, l);
                }
            }
            let vmax = self.ws.vmax[k];
            let sig_v = opts.velocity_noise * vmax + opts.velocity_floor;
            let before = slot.before[i];
            let vb = before.linear.norm() + before.angular.norm() * self.surfaces[k].radius();
            let support = if use_tau && opts.evidence.support {
                mix.torque.ln(-0.5 * self.ws.beyond[k])
            } else {
                0.0
            };
            // A link no wrench explains is at the torque density's floor
            // everywhere: its samples' fits are skipped.
            let floor_r2 = self.ws.wrench_floor[k];
            let torque_max = mix.torque.ln(-0.5 * floor_r2);
            let torque = use_tau && opts.evidence.torque && floor_r2 <= TORQUE_SKIP;
            let ev = LinkEvidence {
                twist: self.ws.twists[k],
                before,
                sig_v,
                sig_b: opts.velocity_noise * vb + opts.velocity_floor,
                ln_peak: -sig_v.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
                    + (2.0 * vmax.max(sig_v)).ln(),
                shared: if use_tau && opts.evidence.torque && !torque {
                    support + torque_max
                } else {
                    support
                },
                torque,
                velocity: opts.evidence.velocity && settled,
                torque_max,
            };
            self.ws.evidence[i] = ev;
            let fit = &self.ws.fits[k];
            let ll_floor = ev.ll_floor(&mix);
            slot.forget(i, decay, w * ll_floor);
            for idx in 0..slot.cand[i].len() {
                let li = slot.cand[i][idx] as usize;
                let (c, n) = (&self.points[base + li], &self.normals[base + li]);
                let ll = ev.ll(fit, mu, &mix, c, n);
                // The stored value is the lazy one: decay old + w ll_floor.
                let mut v = slot.value(i, li) + w * (ll - ll_floor);
                if approach {
                    v += ev.approach_ll(&mix, c, n);
                }
                if taken(self.ws.excl.iter().copied(), k, c, far2) {
                    // Out of the active set at the next prune.
                    v = v.min(slot.top - 2.0 * ACTIVE_GAP);
                }
                slot.set(i, li, v);
                if v > best.0 {
                    best = (v, ll);
                }
            }
        }
        // The refresh slice, in local indices: [r0, r1) and [0, r2). A
        // hypothesis outside the active set is readmitted when its step
        // log-likelihood reaches the best candidate's: the contact may have
        // moved there (slid across a joint onto the next link, or jumped).
        // Its history is unknown (it was not scored), so it comes back as
        // a rival, ln(ambiguity_ratio) below the best: the estimate is
        // ambiguous until the evidence tells them apart, and forgetting
        // alone would have taken the memory's time constant to bring it
        // back. The cheap bounds come first: the link's, then the sample's
        // velocity term with the torque's bound.
        let (r0, r1) = (slot.cursor.min(ns), (slot.cursor + refresh_len).min(ns));
        let r2 = (slot.cursor + refresh_len).saturating_sub(ns);
        let (top, ll_ref) = best;
        let readmit_gap = opts.ambiguity_ratio.ln();
        for (i, k) in slot.links.clone().enumerate() {
            let (a, b) = (self.starts[k], self.starts[k + 1]);
            let ev = self.ws.evidence[i];
            if !every && ev.ll_max(&mix) >= ll_ref {
                let fit = &self.ws.fits[k];
                let z2_limit = ev.z2_limit(&mix, ll_ref);
                let ll_floor = ev.ll_floor(&mix);
                let range = a - base..b - base;
                let refresh =
                    (r0.max(range.start)..r1.min(range.end)).chain(range.start..r2.min(range.end));
                for li in refresh {
                    if slot.is_candidate(li) {
                        continue;
                    }
                    let (c, n) = (&self.points[base + li], &self.normals[base + li]);
                    if ev.z2(c, n) > z2_limit || taken(self.ws.excl.iter().copied(), k, c, far2) {
                        continue;
                    }
                    let ll = ev.ll(fit, mu, &mix, c, n);
                    if ll >= ll_ref {
                        let v = slot.value(i, li) + w * (ll - ll_floor);
                        slot.set(i, li, v.max(top - readmit_gap));
                        slot.add_candidate(i, li);
                    }
                }
            }
            // Sliding: at most max_slide_speed, one neighbour hop per
            // spacing travelled.
            slot.reach[i] += opts.max_slide_speed * dt;
            let spacing = self.surfaces[k].spacing();
            if slot.reach[i] >= spacing {
                slot.reach[i] = slot.reach[i].rem_euclid(spacing);
                let (off, list) = &self.neighbors[k];
                slot.slide(i, off, list, self.slide_cost[k]);
            }
        }
        slot.cursor = (slot.cursor + refresh_len) % ns.max(1);
    }

    /// The slot's estimate: the best hypothesis, its spread, and the best
    /// hypotheses elsewhere; its force and flag are the joint fit's
    /// ([`ContactEstimator::joint_fit`]).
    fn summarize(&mut self, s: usize) -> (ContactEstimate, usize, usize) {
        let slot = &self.slots[s];
        let base = slot.samples.start;
        // The best sample: a candidate (a hypothesis outside the active
        // set was more than ACTIVE_GAP below the last best, and was given
        // the lowest step log-likelihood), the lowest index among equals.
        let mut best = (f64::NEG_INFINITY, 0usize, 0usize);
        for (i, k) in slot.links.clone().enumerate() {
            for &l in &slot.cand[i] {
                let (v, gi) = (slot.value(i, l as usize), base + l as usize);
                if v > best.0 || (v == best.0 && gi < best.2) {
                    best = (v, k, gi);
                }
            }
        }
        let (top, kb, gb) = best;
        self.slots[s].top = top;
        let slot = &self.slots[s];
        let pb = self.points[gb];
        // Alternatives: the best of each other link, and the best place on
        // this link farther than the ambiguity distance.
        let far2 = self.opts.ambiguity_distance.powi(2);
        let mut alts: [(f64, usize, usize); MAX_ESTIMATE_ALTERNATIVES] =
            [(f64::NEG_INFINITY, 0, 0); MAX_ESTIMATE_ALTERNATIVES];
        let mut push = |v: f64, k: usize, gi: usize| {
            if v > alts[MAX_ESTIMATE_ALTERNATIVES - 1].0 {
                let mut p = MAX_ESTIMATE_ALTERNATIVES - 1;
                alts[p] = (v, k, gi);
                while p > 0 && alts[p].0 > alts[p - 1].0 {
                    alts.swap(p, p - 1);
                    p -= 1;
                }
            }
        };
        // An alternative is a mode: a local maximum of the log-weights over
        // the neighbour graph (not the slope of the best's peak just past
        // the ambiguity distance). Modes far below the best do not matter:
        // every sample within ALTERNATIVE_RANGE of it is a candidate.
        let relevant = top - ALTERNATIVE_RANGE;
        for (i, k) in slot.links.clone().enumerate() {
            let mut lb = (f64::NEG_INFINITY, 0usize);
            let (off, list) = &self.neighbors[k];
            let start = self.starts[k] - base;
            for &l in &slot.cand[i] {
                let (l, v) = (l as usize, slot.value(i, l as usize));
                let gi = base + l;
                if v < lb.0 || (v == lb.0 && gi > lb.1) || v < relevant {
                    continue;
                }
                if k == kb && (self.points[gi] - pb).norm_squared() <= far2 {
                    continue;
                }
                let li = l - start;
                let is_mode = list[off[li] as usize..off[li + 1] as usize]
                    .iter()
                    .all(|&j| slot.value(i, start + j as usize) <= v);
                if is_mode {
                    lb = (v, gi);
                }
            }
            if lb.0 > f64::NEG_INFINITY {
                push(lb.0, k, lb.1);
            }
        }
        let mut z = 1.0;
        for a in &alts {
            if a.0 > f64::NEG_INFINITY {
                z += (a.0 - top).exp();
            }
        }
        // The estimate: the posterior mean of the peak's neighbourhood.
        let radius = 0.5 * self.opts.ambiguity_distance;
        let ib = kb - slot.links.start;
        let (mean, _) = slot.spread(&self.points[base..], ib, &pb, radius, top);
        // The spread of the whole link's posterior about the estimate: a
        // ridge of equally likely hypotheses (a candidate curve the motion
        // does not cut) has no second mode, but a wide spread.
        let (_, cov) = slot.spread(&self.points[base..], ib, &mean, f64::INFINITY, top);
        let std = cov.trace().max(0.0).sqrt();
        let pose = self.ws.poses[kb];
        let rot = pose.rotation;
        let mut alternatives = [None; MAX_ESTIMATE_ALTERNATIVES];
        // A ridge of hypotheses (no second mode, a wide spread) is as
        // ambiguous as a rival mode.
        let mut ambiguous = std > self.opts.ambiguity_std;
        for (o, a) in alts.iter().enumerate() {
            if a.0 == f64::NEG_INFINITY {
                continue;
            }
            let p = (a.0 - top).exp() / z;
            ambiguous |= (top - a.0) < self.opts.ambiguity_ratio.ln();
            let pt = self.points[a.2];
            alternatives[o] = Some(EstimateAlternative {
                link: self.links[a.1],
                point: pt,
                point_world: (self.ws.poses[a.1] * nalgebra::Point3::from(pt)).coords,
                probability: p,
            });
        }
        let normal = self.normals[gb];
        let slot = &mut self.slots[s];
        slot.best = Some((kb, gb));
        slot.ambiguous = ambiguous;
        let est = ContactEstimate {
            link: self.links[kb],
            point: mean,
            point_world: (pose * nalgebra::Point3::from(mean)).coords,
            normal,
            normal_world: rot * normal,
            covariance: cov,
            std,
            force: None,
            flag: EstimateFlag::Ambiguous,
            probability: 1.0 / z,
            alternatives,
        };
        (est, kb, gb)
    }

    /// `1 / sigma_j` per joint and the whitened residual: each joint's
    /// calibrated noise combined with the model's error, a fraction of
    /// the external torque's size.
    fn whiten(&mut self) {
        let nv = self.model.nv();
        let ws = &mut self.ws;
        let norm = ws.residual.iter().map(|x| x * x).sum::<f64>().sqrt();
        let rel = self.opts.torque_relative * norm / (nv.max(1) as f64).sqrt();
        for j in 0..nv {
            ws.scale[j] = 1.0 / self.detector.sigma[j].hypot(rel);
            ws.tw[j] = ws.residual[j] * ws.scale[j];
        }
    }

    /// Which robot-level slots are active this step. The first opens with
    /// the detection; another opens when those active have settled, leave
    /// more than `max_unexplained` of the torque unexplained (averaged
    /// over the memory, or over the correlation time: before the others
    /// move to absorb a new contact's torque) and what they leave exceeds
    /// some joint's detection threshold; one beside another closes when
    /// the torque it explains has stayed within the release band, or below
    /// `release_fraction * max_unexplained` of the external torque, or
    /// while it tracks an older one's contact (the same link, within the
    /// ambiguity distance), or while it shares a link with another that
    /// explains the torque without it (`Belief::redundant`), for
    /// `release_time`.
    /// All close with the detection.
    fn pool_flags(&mut self, robot: bool, t: f64, have_tau: bool) {
        let pool = self.pool;
        if !robot {
            self.ws.flags[..pool].fill(false);
            return;
        }
        let mut count = 0;
        for s in 0..pool {
            self.ws.flags[s] = self.slots[s].active;
            count += usize::from(self.slots[s].active);
        }
        if count == 0 {
            self.ws.flags[0] = true;
            return;
        }
        let th = self.detector.thresholds();
        let floor = self.opts.torque_floor;
        let release = self.opts.release_fraction;
        if count >= 2 {
            // A share the torque model's error could be: the opening's
            // threshold, with the release's hysteresis.
            let total = self.ws.residual.iter().map(|x| x * x).sum::<f64>().sqrt();
            let noise = release * self.opts.max_unexplained * total;
            for s in 0..pool {
                let duplicate = self.duplicate(s);
                let slot = &mut self.slots[s];
                if !slot.active {
                    continue;
                }
                let share = slot.explained.iter().map(|x| x * x).sum::<f64>().sqrt();
                let quiet = share < noise
                    || duplicate
                    || slot.redundant
                    || slot
                        .explained
                        .iter()
                        .zip(th)
                        .all(|(e, h)| e.abs() < release * h.max(floor));
                if !quiet {
                    slot.quiet_since = None;
                    continue;
                }
                let since = *slot.quiet_since.get_or_insert(t);
                if t - since + TIME_SLACK >= self.opts.release_time && count >= 2 {
                    self.ws.flags[s] = false;
                    count -= 1;
                }
            }
        }
        let torque = have_tau && self.opts.evidence.torque;
        if count < pool && torque && t - self.last_open >= self.opts.memory {
            let settled = self.slots[..pool]
                .iter()
                .filter(|s| s.active)
                .all(|s| t - s.onset + TIME_SLACK >= self.opts.settle_time);
            let significant = self
                .ws
                .left
                .iter()
                .zip(th)
                .any(|(l, h)| l.abs() > h.max(floor));
            let misfit = self.misfit.max(self.misfit_fast);
            if settled && significant && misfit > self.opts.max_unexplained {
                if let Some(s) = (0..pool).find(|&s| !self.ws.flags[s]) {
                    self.ws.flags[s] = true;
                    self.last_open = t;
                }
            }
        }
    }

    /// Whether robot-level slot `s` tracks the contact an older one does:
    /// its estimate on the same link within the ambiguity distance.
    fn duplicate(&self, s: usize) -> bool {
        let Some((k, gi)) = self.slots[s].best else {
            return false;
        };
        taken(
            older_estimates(&self.slots, self.pool, s, &self.points),
            k,
            &self.points[gi],
            self.opts.ambiguity_distance.powi(2),
        )
    }

    /// The forces of the step's contacts, fitted jointly (each in its
    /// friction cone, at its estimate's sample; [`fit_jointly`]), the
    /// torque they leave, and each estimate's flag at step time `t`.
    fn joint_fit(&mut self, have_tau: bool, dt: f64, t: f64) {
        let m = self.ws.reported.len();
        let torque = have_tau && self.opts.evidence.torque;
        let nv = self.model.nv();
        let mu = self.opts.friction;
        if torque && m > 0 {
            let ws = &mut self.ws;
            for (i, &(_, _, k, gi)) in ws.reported.iter().enumerate() {
                let p = self.points[gi];
                let jac = &ws.jac[k];
                let mut g = Matrix6::zeros();
                for j in 0..nv {
                    let col: Vector6<f64> = jac.column(j) * ws.scale[j];
                    g += col * col.transpose();
                    ws.bcols[i * nv + j] = col;
                    let v = Vector3::new(col[0], col[1], col[2]);
                    let wv = Vector3::new(col[3], col[4], col[5]);
                    ws.cols[i * nv + j] = v + wv.cross(&p);
                }
                ws.gram[i] = g;
                ws.contact[i] = (p, self.normals[gi]);
            }
            fit_jointly(
                nv,
                &ws.tw,
                &ws.cols[..m * nv],
                &ws.bcols[..m * nv],
                &ws.gram[..m],
                &ws.contact[..m],
                mu,
                &mut ws.forces[..m],
                &mut ws.normal,
            );
            // What the contacts explain, and leave (N m, and whitened).
            let (mut left2, mut total2, mut r2) = (0.0, 0.0, 0.0);
            for j in 0..nv {
                let mut l = ws.residual[j];
                for (i, &(s, ..)) in ws.reported.iter().enumerate() {
                    let e = ws.cols[i * nv + j].dot(&ws.forces[i]) / ws.scale[j];
                    self.slots[s].explained[j] = e;
                    l -= e;
                }
                ws.left[j] = l;
                left2 += l * l;
                total2 += ws.residual[j] * ws.residual[j];
                r2 += (l * ws.scale[j]).powi(2);
            }
            // Two robot-level contacts on one link load the same joints,
            // so the joint fit splits one contact's force between them as
            // readily as it explains two: the one the other explains
            // without (its torque left grows by less than the model's
            // error could be) is redundant, and closes.
            for &(s, ..) in ws.reported.iter() {
                self.slots[s].redundant = false;
            }
            let pool = self.pool;
            if let [(s0, _, k0, _), (s1, _, k1, _)] = ws.reported[..] {
                if s0 < pool && s1 < pool && k0 == k1 {
                    let with = left2.sqrt();
                    let mut grown = [0.0; 2];
                    for (i, g) in grown.iter_mut().enumerate() {
                        // The other contact alone, refitted.
                        let o = 1 - i;
                        let mut f = [Vector3::zeros()];
                        fit_jointly(
                            nv,
                            &ws.tw,
                            &ws.cols[o * nv..(o + 1) * nv],
                            &ws.bcols[o * nv..(o + 1) * nv],
                            &ws.gram[o..o + 1],
                            &ws.contact[o..o + 1],
                            mu,
                            &mut f,
                            &mut [],
                        );
                        let alone: f64 = (0..nv)
                            .map(|j| {
                                ((ws.tw[j] - ws.cols[o * nv + j].dot(&f[0])) / ws.scale[j]).powi(2)
                            })
                            .sum();
                        *g = alone.sqrt() - with;
                    }
                    let noise =
                        self.opts.release_fraction * self.opts.max_unexplained * total2.sqrt();
                    let i = usize::from(grown[1] < grown[0]);
                    if grown[i] < noise {
                        self.slots[ws.reported[i].0].redundant = true;
                    }
                }
            }
            // The share of the external torque the contacts leave
            // unexplained, averaged over the memory: a contact missed
            // leaves a quarter to three quarters of it, the right ones a
            // few percent (the Panda in MuJoCo).
            let fraction = if total2 > 0.0 {
                (left2 / total2).sqrt().min(1.0)
            } else {
                0.0
            };
            let a = (-dt / self.opts.memory).exp();
            self.misfit = a * self.misfit + (1.0 - a) * fraction;
            let a = (-dt / self.opts.correlation_time).exp();
            self.misfit_fast = a * self.misfit_fast + (1.0 - a) * fraction;
            // The contacts do not explain the torques (another contact, or
            // a model that is wrong): no place is sure.
            let unexplained = r2 > TORQUE_SKIP || self.misfit > self.opts.max_unexplained;
            // Robot-level contacts found from the torque alone (no flag
            // names their links) are sure only while the torques can
            // determine them: five unknowns each (a point on the surface,
            // a force) against the joints they load. Two on a seven-joint
            // arm are ten against seven, and the velocity constraint,
            // whose motions must keep both points still, leaves the arm
            // one degree of freedom: a fit that explains the torque then
            // says little about where the contacts are.
            let robot = ws.reported.iter().filter(|r| r.0 < pool).count();
            let underdetermined = robot >= 2 && {
                let loaded = (0..nv)
                    .filter(|&j| {
                        ws.reported
                            .iter()
                            .any(|&(s, _, k, _)| s < pool && self.support[k * nv + j])
                    })
                    .count();
                5 * robot > loaded
            };
            for (i, &(s, oi, k, _)) in ws.reported.iter().enumerate() {
                let slot = &mut self.slots[s];
                slot.ambiguous |= unexplained || (s < pool && underdetermined);
                self.out[oi].force = Some(ws.poses[k].rotation * ws.forces[i]);
            }
        } else if !have_tau {
            self.ws.left.fill(0.0);
        }
        for &(s, oi, ..) in &self.ws.reported {
            let slot = &mut self.slots[s];
            let ambiguous = slot.ambiguous;
            self.out[oi].flag = slot.flag(ambiguous, t, self.opts.correlation_time);
            slot.last = Some(self.out[oi]);
        }
    }
}

/// The estimates (link, sample point) of the active robot-level slots
/// older than slot `s` (by onset, then index); none when `s` is not
/// robot-level.
fn older_estimates<'a>(
    slots: &'a [Belief],
    pool: usize,
    s: usize,
    points: &'a [Vector3<f64>],
) -> impl Iterator<Item = (usize, Vector3<f64>)> + 'a {
    let me = slots.get(s).map_or((f64::INFINITY, s), |b| (b.onset, s));
    slots[..if s < pool { pool } else { 0 }]
        .iter()
        .enumerate()
        .filter(move |&(o, other)| o != s && other.active && (other.onset, o) < me)
        .filter_map(move |(_, other)| other.best.map(|(ko, go)| (ko, points[go])))
}

/// Whether sample `c` of link `k` is within `sqrt(far2)` of one of the
/// `excl` estimates on that link.
fn taken(
    excl: impl IntoIterator<Item = (usize, Vector3<f64>)>,
    k: usize,
    c: &Vector3<f64>,
    far2: f64,
) -> bool {
    excl.into_iter()
        .any(|(ko, p)| ko == k && (c - p).norm_squared() <= far2)
}

/// The sliding prior's cost (nats) of one hop on `surface`: `ln 2` per
/// spacing of the link's default sampling travelled, so the prior is per
/// metre, scaled to the link's size, and a finer or coarser sampling of the
/// same link leaves the posterior's width, and the flags read from it, as
/// they are (docs/ESTIMATOR.md, "The sample spacing"). Surfaces of bare
/// samples (no areas) keep `ln 2` per hop.
fn slide_cost(surface: &Surface) -> f64 {
    let area: f64 = surface.weights()[..surface.num_faces()].iter().sum();
    let reference = SamplingOptions::default().resolve_spacing(area);
    if reference > 0.0 && reference.is_finite() {
        std::f64::consts::LN_2 * surface.spacing() / reference
    } else {
        std::f64::consts::LN_2
    }
}
