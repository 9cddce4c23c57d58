//! The run over a decoded series: the model and each link's localizer
//! prepared once ([`prepare`]); then per step the link's body twist (eq. 5,
//! or the finite motion of the position method), Algorithm 1's candidate
//! set with eq. 9 at first contact, the contact tracker or the particle
//! filter of Sec. VI-B, and one [`Row`] per link handed to the caller's
//! sink ([`localize`]). Outputs implement [`Sink`].

use anyhow::{Context, Result};
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;
use velcontact_core::filter::FilterOptions;
use velcontact_core::geometry::{SamplingOptions, Surface};
use velcontact_core::kinematics::{Data, link_twist};
use velcontact_core::localize::{
    Candidates, ContactTracker, LocalizerOptions, SpatialLocalizer, TrackFlag, TrackerOptions,
    VelocityLocalizer, finite_motion_twist,
};
use velcontact_core::model::{LinkId, LoadOptions, Model};
use velcontact_core::spatial::Twist;

use std::collections::VecDeque;

use velcontact_core::localize::SpatialStream;

use super::series::Series;
use super::settings::Settings;
use super::steps::{SeriesSteps, Step, StepSource};

/// An output of the run: it takes every row, in order, with the link's
/// pose (world) and the candidate set its tracker used (link frame).
pub trait Sink {
    /// One step of one link.
    fn step(&mut self, row: &Row, pose: &Isometry3<f64>, cands: &StepCandidates) -> Result<()>;
}

/// One row of results.
#[derive(Clone, Debug)]
pub struct Row {
    /// Header stamp (ns).
    pub t_ns: i64,
    /// Link index into the settings' links.
    pub link: usize,
    /// Whether the step is in a contact window.
    pub in_contact: bool,
    /// Estimate in the link frame.
    pub local: Option<Vector3<f64>>,
    /// Estimate in the world.
    pub world: Option<Vector3<f64>>,
    /// Candidate samples.
    pub n_candidates: usize,
    /// Tracker flag.
    pub flag: TrackFlag,
    /// The estimate's posterior probability among the tracker's hypotheses
    /// (NaN without one, or from the particle filter).
    pub probability: f64,
    /// The runner-up hypothesis (link frame) with its probability.
    pub alternative: Option<(Vector3<f64>, f64)>,
}

/// The model and the links' localizers, built once and shared by files.
pub struct Prepared {
    /// The robot.
    pub model: Model,
    /// Per link: its id and localizer.
    pub links: Vec<(LinkId, VelocityLocalizer)>,
    /// Per link: whether the particle filter runs on it rather than the
    /// tracker.
    pub particle: Vec<bool>,
    /// Per link: which method runs, and why, for the summary.
    pub choice: Vec<String>,
    /// The run-time estimator (`--link auto`, `--detect`), in place of the
    /// per-link localizers.
    pub estimator: Option<velcontact_core::estimator::ContactEstimator>,
}

/// Loads the URDF and builds each link's surface.
pub fn prepare(s: &Settings) -> Result<Prepared> {
    let model = Model::from_urdf_file(
        &s.urdf,
        &LoadOptions {
            floating_base: s.floating_base,
            package_dirs: s.package_dirs.clone(),
            ..Default::default()
        },
    )
    .with_context(|| format!("loading {}", s.urdf.display()))?;
    prepare_model(s, model)
}

/// [`prepare`] for a model already loaded (Python's `localize_log` given a
/// `RobotModel`); the settings' URDF only names it in messages.
pub fn prepare_model(s: &Settings, model: Model) -> Result<Prepared> {
    let mut links = Vec::new();
    let (mut particles, mut choice) = (Vec::new(), Vec::new());
    if s.estimator() {
        let est = super::estimate::prepare_estimator(s, &model)?;
        let names: Vec<&str> = est
            .links()
            .iter()
            .map(|&l| model.link(l).name.as_str())
            .collect();
        choice.push(format!(
            "run-time estimator over {} link(s){}: {}",
            names.len(),
            if s.auto_links {
                " (--link auto: every link with collision geometry that a joint moves)"
            } else {
                ""
            },
            names.join(", ")
        ));
        return Ok(Prepared {
            model,
            links,
            particle: particles,
            choice,
            estimator: Some(est),
        });
    }
    for (name, spacing, eps) in &s.links {
        let id = model
            .link_id(name)
            .with_context(|| format!("--link {name}"))?;
        let surface = Surface::from_link(
            &model,
            id,
            &SamplingOptions {
                spacing: Some(*spacing),
                ..Default::default()
            },
        )
        .with_context(|| format!("surface of link '{name}' ({})", s.urdf.display()))?;
        let opts = LocalizerOptions {
            eps: *eps,
            exact: !s.sampled,
            ..Default::default()
        };
        let plane = surface.motion_plane();
        let (particle, why) = if !s.filter_auto {
            (
                s.particle,
                if s.particle {
                    "--filter particle"
                } else {
                    "--filter none"
                }
                .to_string(),
            )
        } else {
            match plane {
                Some(n) => (
                    false,
                    format!(
                        "its motion is planar (normal {:.3} {:.3} {:.3} in the link frame)",
                        n.x, n.y, n.z
                    ),
                ),
                None => (
                    true,
                    "its motion is spatial, so the velocity constraint leaves curves \
                     that the filter collapses over time"
                        .to_string(),
                ),
            }
        };
        let method = if particle {
            "particle filter"
        } else {
            "contact tracker"
        };
        choice.push(format!("link '{name}': {method}: {why}"));
        particles.push(particle);
        links.push((id, VelocityLocalizer::new(surface, opts)?));
    }
    Ok(Prepared {
        model,
        links,
        particle: particles,
        choice,
        estimator: None,
    })
}

/// What one file gave.
pub struct Outcome {
    /// Joint-state steps used.
    pub steps: usize,
    /// Estimates written (over all links).
    pub estimates: usize,
    /// Steps in contact (over all links).
    pub in_contact: usize,
    /// Skipped messages and steps, and why.
    pub skipped: Vec<String>,
    /// Names in the messages that the model does not have.
    pub extra_names: Vec<String>,
    /// What ran on this file, for the summary (the estimator's detection).
    pub notes: Vec<String>,
}

/// Localizes over a decoded series, calling `sink` with every row and the
/// link's pose and candidate points (link frame), on the current rayon
/// pool ([`velcontact_core::on_pool`]: from a thread outside any, moved
/// onto the global pool at once, as the command runs each file, rather
/// than each batch's parallel passes handing their work over).
pub fn localize(
    s: &Settings,
    p: &Prepared,
    series: &Series,
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    sink: impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()> + Send,
) -> Result<Outcome> {
    let mut steps = SeriesSteps::new(series, s.floating_base, p.model.nq(), name);
    localize_steps(s, p, &mut steps, name, progress, sink)
}

/// [`localize`] over any [`StepSource`]: a series in memory or a file
/// streamed ([`super::stream::StreamSteps`]), with the same rows.
pub fn localize_steps(
    s: &Settings,
    p: &Prepared,
    steps: &mut (dyn StepSource + Send),
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    sink: impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()> + Send,
) -> Result<Outcome> {
    velcontact_core::on_pool(|| localize_on_pool(s, p, steps, name, progress, sink))
}

/// Steps per batch. Each slot holds its own candidate buffers: 256 steps
/// keep them in cache (2048 ran 35% slower).
const BATCH: usize = 256;

/// A batch of steps, as they came and once computed.
#[derive(Default)]
struct Batch {
    /// Steps in the batch.
    n: usize,
    /// Index (among all steps) of its first.
    k0: usize,
    stamps: Vec<i64>,
    t: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// A floating base's state (usable steps only).
    base: Vec<Option<(Isometry3<f64>, Twist)>>,
    usable: Vec<bool>,
    in_contact: Vec<bool>,
    /// Per step and link.
    slots: Vec<Slot>,
}

impl Batch {
    fn new(nl: usize) -> Self {
        Self {
            slots: (0..BATCH * nl).map(|_| Slot::default()).collect(),
            ..Default::default()
        }
    }

    fn clear(&mut self, k0: usize) {
        self.n = 0;
        self.k0 = k0;
        self.stamps.clear();
        self.t.clear();
        self.q.clear();
        self.qd.clear();
        self.base.clear();
        self.usable.clear();
        self.in_contact.clear();
    }
}

/// The position method's memory between batches: the links' poses at the
/// last step of the batch before, and whether that step was usable.
struct Before {
    poses: Vec<Isometry3<f64>>,
    usable: bool,
    t: f64,
}

/// A step's rows held until the particle filter's estimates for it come
/// (0.12 s of steps later), with copies of what the sink reads.
struct HeldStep {
    /// Its index among the usable steps (the filter streams' count).
    k: usize,
    rows: Vec<HeldRow>,
}

/// One link's row of a held step.
struct HeldRow {
    row: Row,
    pose: Isometry3<f64>,
    zs: Vec<Vector3<f64>>,
    idx: Vec<u32>,
    nv: Vec<f64>,
}

/// [`localize_steps`] on a thread of the pool that runs it.
fn localize_on_pool(
    s: &Settings,
    p: &Prepared,
    source: &mut (dyn StepSource + Send),
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    mut sink: impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()> + Send,
) -> Result<Outcome> {
    let m = &p.model;
    let nq = m.nq();
    let nl = p.links.len();
    let mut skipped = Vec::new();
    // The particle filter's links: a stream each, fed the usable steps,
    // which gives each step's estimate once later steps cannot change it;
    // the rows wait for them in `held`.
    let spatial: Vec<Option<SpatialLocalizer>> = p
        .links
        .iter()
        .zip(&p.particle)
        .map(|((id, loc), &on)| {
            on.then(|| {
                let fo: FilterOptions = SpatialLocalizer::default_filter_options(loc.surface());
                SpatialLocalizer::new(loc.surface().clone(), *id, Some(fo))
            })
            .transpose()
        })
        .collect::<velcontact_core::Result<_>>()?;
    let mut streams: Vec<Option<velcontact_core::localize::SpatialStream<'_>>> = spatial
        .iter()
        .map(|sl| sl.as_ref().map(|sl| sl.stream(true)).transpose())
        .collect::<velcontact_core::Result<_>>()?;
    let any_filter = streams.iter().any(Option::is_some);
    let mut held: VecDeque<HeldStep> = VecDeque::new();
    let mut spare: Vec<HeldStep> = Vec::new();
    let mut got = vec![0usize; nl];
    let mut trackers: Vec<ContactTracker> = p
        .links
        .iter()
        .map(|(_, l)| ContactTracker::new(l.clone(), TrackerOptions::default()))
        .collect();
    let (mut estimates, mut contacts, mut usable_steps) = (0usize, 0usize, 0usize);
    let mut window_hit = vec![false; s.windows.len()];
    let (mut t_first, mut t_last) = (None, 0.0);
    // Batches of steps: kinematics and candidate sets in parallel (they are
    // independent per step), then the trackers and the sink in order (they
    // are not). The trackers and sink of one batch run beside the
    // computation of the next, through `rayon::join` on the pool's own
    // threads: on two cores, one thread starts the next batch while the
    // other runs the serial part, then joins it. (A dedicated thread for
    // the serial part ran 15% slower: three busy threads on two cores.)
    let mut cur = Batch::new(nl);
    let mut fill = Batch::new(nl);
    let mut have_cur = false;
    let mut before = Before {
        poses: vec![Isometry3::identity(); nl],
        usable: false,
        t: 0.0,
    };
    let ctx = |t: f64| format!("{name}: joint state at t = {t:.6} s");
    // Kinematics and candidate sets of a batch; `before` holds the link
    // poses of the step before the batch on entry and of its last step on
    // exit (the position method's finite motion).
    let compute = |b: &mut Batch, before: &mut Before| {
        if let Some(pb) = progress {
            pb.set_position(b.k0 as u64);
        }
        let n = b.n;
        // The velocity method's candidate sets need only their own step's
        // kinematics: one pass does both while the slot is in cache. The
        // position method's finite motion needs the step before, so its
        // kinematics come first for the whole batch.
        let fused = !s.position;
        let Batch {
            t,
            q,
            qd,
            base,
            usable,
            in_contact,
            slots,
            ..
        } = b;
        let (t, q, qd, base, usable, in_contact) = (&*t, &*q, &*qd, &*base, &*usable, &*in_contact);
        slots[..n * nl]
            .par_chunks_mut(nl)
            .enumerate()
            .for_each_init(
                || Data::new(m),
                |data, (j, slots)| {
                    if !usable[j] {
                        return;
                    }
                    let (qj, qdj) = (&q[j * nq..(j + 1) * nq], &qd[j * nq..(j + 1) * nq]);
                    if let Err(e) = step_kinematics(m, data, p, qj, qdj, base[j].as_ref(), slots) {
                        slots[0].err = Some(e.context(ctx(t[j])));
                        return;
                    }
                    if fused && in_contact[j] {
                        for ((_, loc), slot) in p.links.iter().zip(slots.iter_mut()) {
                            if let Err(e) =
                                loc.candidates_into(&slot.twist, None, None, &mut slot.cands)
                            {
                                slot.err = Some(anyhow::Error::from(e).context(ctx(t[j])));
                                break;
                            }
                        }
                    }
                },
            );
        if fused || n == 0 {
            return;
        }
        // The position method: each step's finite motion since the one
        // before (Sec. V-A); a first step keeps eq. 5.
        let mut prev: Vec<Isometry3<f64>> = Vec::with_capacity(n * nl);
        prev.extend_from_slice(&before.poses);
        for j in 0..n - 1 {
            prev.extend(slots[j * nl..(j + 1) * nl].iter().map(|sl| sl.pose));
        }
        let (prev, before_usable, before_t) = (&prev, before.usable, before.t);
        slots[..n * nl]
            .par_chunks_mut(nl)
            .enumerate()
            .for_each(|(j, slots)| {
                if !usable[j] || slots[0].err.is_some() {
                    return;
                }
                let (was_usable, t0) = if j == 0 {
                    (before_usable, before_t)
                } else {
                    (usable[j - 1], t[j - 1])
                };
                for ((_, loc), (li, slot)) in p.links.iter().zip(slots.iter_mut().enumerate()) {
                    let r = (|| -> Result<()> {
                        if was_usable {
                            let p0 = prev[j * nl + li];
                            slot.twist = finite_motion_twist(&p0, &slot.pose, t[j] - t0)?;
                        }
                        if in_contact[j] {
                            loc.candidates_into(&slot.twist, None, None, &mut slot.cands)?;
                        }
                        Ok(())
                    })();
                    if let Err(e) = r {
                        slot.err = Some(e.context(ctx(t[j])));
                        break;
                    }
                }
            });
        for li in 0..nl {
            before.poses[li] = slots[(n - 1) * nl + li].pose;
        }
        before.usable = usable[n - 1];
        before.t = t[n - 1];
    };
    // The rows of a step to the sink, counted.
    let mut emit = |row: &Row, pose: &Isometry3<f64>, cands: &StepCandidates| -> Result<()> {
        contacts += row.in_contact as usize;
        estimates += row.local.is_some() as usize;
        sink(row, pose, cands)
    };
    // The trackers and the sink over a computed batch.
    let mut serial = |b: &mut Batch| -> Result<()> {
        for j in 0..b.n {
            if !b.usable[j] {
                continue;
            }
            let (tj, in_contact) = (b.t[j], b.in_contact[j]);
            let row = &mut b.slots[j * nl..(j + 1) * nl];
            if let Some(e) = row.iter_mut().find_map(|r| r.err.take()) {
                return Err(e);
            }
            let k = usable_steps;
            usable_steps += 1;
            let mut step_held = if any_filter {
                let mut h = spare.pop().unwrap_or(HeldStep {
                    k,
                    rows: Vec::new(),
                });
                h.k = k;
                Some(h)
            } else {
                None
            };
            for (li, (slot, tr)) in row.iter_mut().zip(trackers.iter_mut()).enumerate() {
                let st = tr.step_timed(Some(tj), &slot.twist, in_contact, Some(&mut slot.cands))?;
                let pose = slot.pose;
                let by_filter = streams[li].is_some();
                if let Some(stream) = &mut streams[li] {
                    stream.push(tj, slot.eq5, pose, in_contact)?;
                }
                let out = Row {
                    t_ns: b.stamps[j],
                    link: li,
                    in_contact,
                    local: if by_filter { None } else { st.estimate },
                    world: if by_filter {
                        None
                    } else {
                        st.estimate.map(|e| (pose * Point3::from(e)).coords)
                    },
                    n_candidates: st.num_candidates,
                    flag: st.flag,
                    probability: if by_filter { f64::NAN } else { st.probability },
                    alternative: if by_filter {
                        None
                    } else {
                        st.alternatives[0].map(|a| (a.point, a.probability))
                    },
                };
                let cands =
                    StepCandidates::new(tr.candidates(), tr.localizer().surface(), in_contact);
                match &mut step_held {
                    None => emit(&out, &pose, &cands)?,
                    Some(h) => {
                        if h.rows.len() <= li {
                            h.rows.push(HeldRow {
                                row: out.clone(),
                                pose,
                                zs: Vec::new(),
                                idx: Vec::new(),
                                nv: Vec::new(),
                            });
                        }
                        let r = &mut h.rows[li];
                        (r.row, r.pose) = (out, pose);
                        r.zs.clear();
                        r.zs.extend_from_slice(cands.zs);
                        r.idx.clear();
                        r.idx.extend_from_slice(cands.idx);
                        r.nv.clear();
                        r.nv.extend_from_slice(cands.nv);
                    }
                }
            }
            if let Some(h) = step_held {
                held.push_back(h);
                take_estimates(&mut streams, &mut held, &mut got);
                release(&mut held, &mut spare, &got, &streams, p, &mut emit)?;
            }
        }
        Ok(())
    };
    let mut k_next = 0usize;
    let mut push = |st: &Step<'_>| -> Result<()> {
        let usable = match &st.base {
            Some(Err(why)) => {
                skipped.push(format!("{}: {why}", ctx(st.t)));
                false
            }
            _ => true,
        };
        let in_contact = usable
            && if !s.windows.is_empty() {
                s.windows.iter().any(|&(a, b)| st.t >= a && st.t <= b)
            } else if s.contact_topic.is_some() {
                st.contact
            } else {
                true
            };
        for (hit, &(a, b)) in window_hit.iter_mut().zip(&s.windows) {
            *hit |= st.t >= a && st.t <= b;
        }
        t_first.get_or_insert(st.t);
        t_last = st.t;
        let b = &mut fill;
        b.stamps.push(st.stamp_ns);
        b.t.push(st.t);
        b.q.extend_from_slice(st.q);
        b.qd.extend_from_slice(st.qd);
        b.base.push(st.base.and_then(|r| r.ok()));
        b.usable.push(usable);
        b.in_contact.push(in_contact);
        b.n += 1;
        k_next += 1;
        if b.n == BATCH {
            if have_cur {
                let (done, ()) =
                    rayon::join(|| serial(&mut cur), || compute(&mut fill, &mut before));
                done?;
            } else {
                compute(&mut fill, &mut before);
            }
            std::mem::swap(&mut cur, &mut fill);
            fill.clear(k_next);
            have_cur = true;
        }
        Ok(())
    };
    let mut log_skipped = source.run(&mut push)?;
    if fill.n > 0 {
        if have_cur {
            let (done, ()) = rayon::join(|| serial(&mut cur), || compute(&mut fill, &mut before));
            done?;
        } else {
            compute(&mut fill, &mut before);
        }
        serial(&mut fill)?;
    } else if have_cur {
        serial(&mut cur)?;
    }
    for s in streams.iter_mut().flatten() {
        s.finish()?;
    }
    take_estimates(&mut streams, &mut held, &mut got);
    release(&mut held, &mut spare, &got, &streams, p, &mut emit)?;
    debug_assert!(
        held.is_empty(),
        "every held step has its estimates at the end"
    );
    if let Some(pb) = progress {
        pb.set_position(k_next as u64);
    }
    // A window that holds no joint state is a mistake (a time from another
    // log, or in the wrong units): said, and counted as skipped (exit 3).
    for (&(a, b), hit) in s.windows.iter().zip(&window_hit) {
        if !hit {
            skipped.push(format!(
                "{name}: --window {a}:{b} s holds no joint state (they span {:.3} to {:.3} s from the log's start)",
                t_first.unwrap_or(0.0),
                t_last
            ));
        }
    }
    log_skipped.extend(skipped);
    Ok(Outcome {
        steps: usable_steps,
        estimates,
        in_contact: contacts,
        skipped: log_skipped,
        extra_names: source.info().extra_names.clone(),
        notes: Vec::new(),
    })
}

/// Moves the particle filter streams' new estimates into the held steps
/// (world frame; each link's row gets its point in the link frame too).
fn take_estimates(
    streams: &mut [Option<SpatialStream<'_>>],
    held: &mut VecDeque<HeldStep>,
    got: &mut [usize],
) {
    for (li, stream) in streams.iter_mut().enumerate() {
        let Some(stream) = stream else { continue };
        while let Some((k, w)) = stream.pop() {
            got[li] = k + 1;
            let front = held.front().map_or(k, |h| h.k);
            if let Some(h) = held.get_mut(k - front) {
                let r = &mut h.rows[li];
                r.row.world = w;
                r.row.local = w.map(|w| r.pose.inverse_transform_point(&Point3::from(w)).coords);
            }
        }
    }
}

/// Hands the held steps whose every filtered link has its estimate to the
/// sink, in order, and keeps their buffers for reuse.
fn release(
    held: &mut VecDeque<HeldStep>,
    spare: &mut Vec<HeldStep>,
    got: &[usize],
    streams: &[Option<SpatialStream<'_>>],
    p: &Prepared,
    emit: &mut impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()>,
) -> Result<()> {
    while let Some(h) = held.front() {
        let ready = streams
            .iter()
            .zip(got)
            .all(|(s, &g)| s.is_none() || g > h.k);
        if !ready {
            break;
        }
        let h = held.pop_front().expect("front");
        for (r, (_, loc)) in h.rows.iter().zip(&p.links) {
            let cands = StepCandidates {
                zs: &r.zs,
                idx: &r.idx,
                nv: &r.nv,
                surface: loc.surface(),
            };
            emit(&r.row, &r.pose, &cands)?;
        }
        spare.push(h);
    }
    Ok(())
}

/// One step's candidate set for one link as its tracker used it, read
/// only by sinks that want it (the CSV does not): the exact zero set's
/// points, or the candidate samples' indices and their normal velocities;
/// all empty outside contact.
pub struct StepCandidates<'a> {
    zs: &'a [Vector3<f64>],
    idx: &'a [u32],
    nv: &'a [f64],
    surface: &'a Surface,
}

impl<'a> StepCandidates<'a> {
    /// The candidate set `c` on `surface`, or none outside contact.
    fn new(c: &'a Candidates, surface: &'a Surface, active: bool) -> Self {
        let (zs, idx, nv): (&[Vector3<f64>], &[u32], &[f64]) = if !active {
            (&[], &[], &[])
        } else if !c.zero_set.points.is_empty() {
            (&c.zero_set.points, &[], &[])
        } else {
            (&[], &c.indices, &c.normal_velocity)
        };
        Self {
            zs,
            idx,
            nv,
            surface,
        }
    }

    /// The candidate points (link frame, m): the exact zero set's points, or
    /// the candidate samples; none outside contact.
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + 'a {
        let surface = self.surface;
        self.zs
            .iter()
            .copied()
            .chain(self.idx.iter().map(move |&i| surface.points()[i as usize]))
    }

    /// The normal velocity `c_n` (m/s) at each of [`StepCandidates::points`],
    /// in the same order: 0 on the exact zero set, the sample's own within
    /// the threshold for sampled candidates.
    pub fn normal_velocity(&self) -> impl Iterator<Item = f64> + 'a {
        std::iter::repeat_n(0.0, self.zs.len()).chain(self.nv.iter().copied())
    }
}

/// One step and link of a batch: its twist (eq. 5, or the position
/// method's finite motion), its eq. 5 twist (for the particle filter),
/// pose and candidate set.
#[derive(Default)]
struct Slot {
    twist: Twist,
    eq5: Twist,
    pose: Isometry3<f64>,
    cands: Candidates,
    err: Option<anyhow::Error>,
}

/// Kinematics of one step for every link: its pose and body twist (eq. 5).
fn step_kinematics(
    m: &Model,
    data: &mut Data,
    p: &Prepared,
    q: &[f64],
    qd: &[f64],
    base: Option<&(Isometry3<f64>, Twist)>,
    slots: &mut [Slot],
) -> Result<()> {
    for ((id, _), slot) in p.links.iter().zip(slots.iter_mut()) {
        slot.twist = link_twist(m, data, *id, q, qd, base.map(|b| &b.0), base.map(|b| &b.1))?;
        slot.eq5 = slot.twist;
        slot.pose = data.link_pose(m, *id);
    }
    Ok(())
}
