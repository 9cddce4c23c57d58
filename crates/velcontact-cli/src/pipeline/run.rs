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

use super::series::{BaseState, Series};
use super::settings::Settings;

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
    velcontact_core::on_pool(|| localize_on_pool(s, p, series, name, progress, sink))
}

/// One link's particle-filter estimates (world frame), one per step.
type FilterSeries = Vec<Option<Vector3<f64>>>;

/// [`localize`] on a thread of the pool that runs it.
fn localize_on_pool(
    s: &Settings,
    p: &Prepared,
    series: &Series,
    name: &str,
    progress: Option<&indicatif::ProgressBar>,
    mut sink: impl FnMut(&Row, &Isometry3<f64>, &StepCandidates) -> Result<()> + Send,
) -> Result<Outcome> {
    let m = &p.model;
    let nq = m.nq();
    let steps = series.stamps.len();
    let mut skipped = Vec::new();
    let (t, qd, base) = super::series::step_inputs(series, s.floating_base, nq, name)?;
    let qd: &[f64] = &qd;
    let mut usable = vec![true; steps];
    if let Some(b) = &base {
        for (k, st) in b.iter().enumerate() {
            if let Err(why) = st {
                usable[k] = false;
                skipped.push(format!("{name}: joint state at t = {:.6} s: {why}", t[k]));
            }
        }
    }
    let in_contact: Vec<bool> = (0..steps)
        .map(|k| {
            usable[k]
                && if !s.windows.is_empty() {
                    s.windows.iter().any(|&(a, b)| t[k] >= a && t[k] <= b)
                } else if s.contact_topic.is_some() {
                    let i = series.contact.partition_point(|c| c.0 <= series.stamps[k]);
                    i > 0 && series.contact[i - 1].1
                } else {
                    true
                }
        })
        .collect();
    // A window that holds no joint state is a mistake (a time from another
    // log, or in the wrong units): said, and counted as skipped (exit 3).
    for &(a, b) in &s.windows {
        if !t.iter().any(|&tk| tk >= a && tk <= b) {
            skipped.push(format!(
                "{name}: --window {a}:{b} s holds no joint state (they span {:.3} to {:.3} s from the log's start)",
                t.first().copied().unwrap_or(0.0),
                t.last().copied().unwrap_or(0.0)
            ));
        }
    }
    let bp = |k: usize| base.as_ref().and_then(|b| b[k].as_ref().ok().map(|x| x.0));
    #[allow(clippy::type_complexity)]
    let bt = |k: usize| base.as_ref().and_then(|b| b[k].as_ref().ok().map(|x| x.1));
    // The particle filter runs over the whole series first (it is batch).
    let filtered: Option<Vec<Option<FilterSeries>>> = if p.particle.iter().any(|&x| x) {
        let idx: Vec<usize> = (0..steps).filter(|&k| usable[k]).collect();
        let qs: Vec<f64> = idx
            .iter()
            .flat_map(|&k| series.q[k * nq..(k + 1) * nq].iter().copied())
            .collect();
        let qds: Vec<f64> = idx
            .iter()
            .flat_map(|&k| qd[k * nq..(k + 1) * nq].iter().copied())
            .collect();
        let flags: Vec<bool> = idx.iter().map(|&k| in_contact[k]).collect();
        let bps: Option<Vec<Isometry3<f64>>> = base
            .as_ref()
            .map(|_| idx.iter().map(|&k| bp(k).expect("usable")).collect());
        let bts: Option<Vec<Twist>> = base
            .as_ref()
            .map(|_| idx.iter().map(|&k| bt(k).expect("usable")).collect());
        let mut per_link = Vec::new();
        for ((id, loc), &on) in p.links.iter().zip(&p.particle) {
            if !on {
                per_link.push(None);
                continue;
            }
            let fo: FilterOptions = SpatialLocalizer::default_filter_options(loc.surface());
            let sl = SpatialLocalizer::new(loc.surface().clone(), *id, Some(fo))?;
            let ts: Vec<f64> = idx.iter().map(|&k| t[k]).collect();
            let est = sl.localize_series_timed(
                m,
                &qs,
                &qds,
                &flags,
                Some(&ts),
                bps.as_deref(),
                bts.as_deref(),
            )?;
            let mut full = vec![None; steps];
            for (j, &k) in idx.iter().enumerate() {
                full[k] = est[j];
            }
            per_link.push(Some(full));
        }
        Some(per_link)
    } else {
        None
    };
    let nl = p.links.len();
    let mut trackers: Vec<ContactTracker> = p
        .links
        .iter()
        .map(|(_, l)| ContactTracker::new(l.clone(), TrackerOptions::default()))
        .collect();
    let (mut estimates, mut contacts) = (0usize, 0usize);
    // Batches of steps: kinematics and candidate sets in parallel (they are
    // independent per step), then the trackers and the sink in order (they
    // are not). Each slot holds its own candidate buffers: 256 steps keep
    // them in cache (2048 ran 35% slower). The trackers and sink of one
    // batch run beside the computation of the next, through `rayon::join`
    // on the pool's own threads: on two cores, one thread starts the next
    // batch while the other runs the serial part, then joins it. (A
    // dedicated thread for the serial part ran 15% slower: three busy
    // threads on two cores.)
    const BATCH: usize = 256;
    let cap = BATCH.min(steps) * nl;
    let mut cur: Vec<Slot> = (0..cap).map(|_| Slot::default()).collect();
    let mut next: Vec<Slot> = (0..cap).map(|_| Slot::default()).collect();
    let mut poses: Vec<Isometry3<f64>> = if s.position {
        vec![Isometry3::identity(); (BATCH.min(steps) + 1) * nl]
    } else {
        Vec::new()
    };
    let (usable, in_contact, t) = (&usable, &in_contact, &t);
    let base = &base;
    // Kinematics and candidate sets of the batch starting at `k0`; `poses`
    // holds the link poses of the step before the batch on entry and of
    // its last step on exit (the position method's finite motion).
    let ctx = |k: usize| format!("{name}: joint state at t = {:.6} s", t[k]);
    let compute = |k0: usize, slots: &mut [Slot], poses: &mut [Isometry3<f64>]| {
        let k1 = (k0 + BATCH).min(steps);
        if let Some(pb) = progress {
            pb.set_position(k0 as u64);
        }
        // The velocity method's candidate sets need only their own step's
        // kinematics: one pass does both while the slot is in cache. The
        // position method's finite motion needs the step before, so its
        // kinematics come first for the whole batch.
        let fused = !s.position;
        slots[..(k1 - k0) * nl]
            .par_chunks_mut(nl)
            .enumerate()
            .for_each_init(
                || Data::new(m),
                |data, (j, slots)| {
                    let k = k0 + j;
                    if !usable[k] {
                        return;
                    }
                    if let Err(e) = step_kinematics(m, data, p, series, qd, base, k, slots) {
                        slots[0].err = Some(e.context(ctx(k)));
                        return;
                    }
                    if fused && in_contact[k] {
                        for ((_, loc), slot) in p.links.iter().zip(slots.iter_mut()) {
                            if let Err(e) =
                                loc.candidates_into(&slot.twist, None, None, &mut slot.cands)
                            {
                                slot.err = Some(anyhow::Error::from(e).context(ctx(k)));
                                break;
                            }
                        }
                    }
                },
            );
        if fused {
            return;
        }
        // The position method: each step's finite motion since the one
        // before (Sec. V-A), from the batch's poses after those of the step
        // before it; a first step keeps eq. 5.
        for j in 0..k1 - k0 {
            for li in 0..nl {
                poses[(j + 1) * nl + li] = slots[j * nl + li].pose;
            }
        }
        let poses_ref = &*poses;
        slots[..(k1 - k0) * nl]
            .par_chunks_mut(nl)
            .enumerate()
            .for_each(|(j, slots)| {
                let k = k0 + j;
                if !usable[k] || slots[0].err.is_some() {
                    return;
                }
                for ((_, loc), (li, slot)) in p.links.iter().zip(slots.iter_mut().enumerate()) {
                    let r = (|| -> Result<()> {
                        if k > 0 && usable[k - 1] {
                            let p0 = poses_ref[j * nl + li];
                            slot.twist = finite_motion_twist(&p0, &slot.pose, t[k] - t[k - 1])?;
                        }
                        if in_contact[k] {
                            loc.candidates_into(&slot.twist, None, None, &mut slot.cands)?;
                        }
                        Ok(())
                    })();
                    if let Err(e) = r {
                        slot.err = Some(e.context(ctx(k)));
                        break;
                    }
                }
            });
        for li in 0..nl {
            poses[li] = slots[(k1 - k0 - 1) * nl + li].pose;
        }
    };
    // The trackers and the sink over the computed batch starting at `k0`.
    let mut serial = |k0: usize, slots: &mut [Slot]| -> Result<()> {
        let k1 = (k0 + BATCH).min(steps);
        for k in k0..k1 {
            if !usable[k] {
                continue;
            }
            let row = &mut slots[(k - k0) * nl..(k - k0 + 1) * nl];
            if let Some(e) = row.iter_mut().find_map(|r| r.err.take()) {
                return Err(e);
            }
            for (li, (slot, tr)) in row.iter_mut().zip(trackers.iter_mut()).enumerate() {
                let st = tr.step_timed(
                    Some(t[k]),
                    &slot.twist,
                    in_contact[k],
                    Some(&mut slot.cands),
                )?;
                let pose = slot.pose;
                let by_filter = filtered.as_ref().and_then(|f| f[li].as_ref());
                let (local, world) = match by_filter {
                    Some(f) => {
                        let w = f[k];
                        (
                            w.map(|w| pose.inverse_transform_point(&Point3::from(w)).coords),
                            w,
                        )
                    }
                    None => (
                        st.estimate,
                        st.estimate.map(|e| (pose * Point3::from(e)).coords),
                    ),
                };
                contacts += in_contact[k] as usize;
                estimates += local.is_some() as usize;
                sink(
                    &Row {
                        t_ns: series.stamps[k],
                        link: li,
                        in_contact: in_contact[k],
                        local,
                        world,
                        n_candidates: st.num_candidates,
                        flag: st.flag,
                        probability: if by_filter.is_some() {
                            f64::NAN
                        } else {
                            st.probability
                        },
                        alternative: if by_filter.is_some() {
                            None
                        } else {
                            st.alternatives[0].map(|a| (a.point, a.probability))
                        },
                    },
                    &pose,
                    &StepCandidates {
                        cands: tr.candidates(),
                        surface: tr.localizer().surface(),
                        active: in_contact[k],
                    },
                )?;
            }
        }
        Ok(())
    };
    if steps > 0 {
        compute(0, &mut cur, &mut poses);
    }
    for k0 in (0..steps).step_by(BATCH) {
        let k_next = k0 + BATCH;
        let done = if k_next < steps {
            let (done, ()) = rayon::join(
                || serial(k0, &mut cur),
                || compute(k_next, &mut next, &mut poses),
            );
            done
        } else {
            serial(k0, &mut cur)
        };
        done?;
        std::mem::swap(&mut cur, &mut next);
    }
    if let Some(pb) = progress {
        pb.set_position(steps as u64);
    }
    let mut all_skipped = series.scan.skipped.clone();
    all_skipped.extend(skipped);
    Ok(Outcome {
        steps: usable.iter().filter(|u| **u).count(),
        estimates,
        in_contact: contacts,
        skipped: all_skipped,
        extra_names: series.extra_names.clone(),
        notes: Vec::new(),
    })
}

/// One step's candidate set for one link as its tracker used it, read
/// only by sinks that want it (the CSV does not).
pub struct StepCandidates<'a> {
    cands: &'a Candidates,
    surface: &'a Surface,
    active: bool,
}

impl<'a> StepCandidates<'a> {
    /// The exact zero set's points, or the candidate samples' indices and
    /// their normal velocities; all empty outside contact.
    fn parts(&self) -> (&'a [Vector3<f64>], &'a [u32], &'a [f64]) {
        let c = self.cands;
        if !self.active {
            (&[], &[], &[])
        } else if !c.zero_set.points.is_empty() {
            (&c.zero_set.points, &[], &[])
        } else {
            (&[], &c.indices, &c.normal_velocity)
        }
    }

    /// The candidate points (link frame, m): the exact zero set's points, or
    /// the candidate samples; none outside contact.
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + 'a {
        let ((zs, idx, _), surface) = (self.parts(), self.surface);
        zs.iter()
            .copied()
            .chain(idx.iter().map(move |&i| surface.points()[i as usize]))
    }

    /// The normal velocity `c_n` (m/s) at each of [`StepCandidates::points`],
    /// in the same order: 0 on the exact zero set, the sample's own within
    /// the threshold for sampled candidates.
    pub fn normal_velocity(&self) -> impl Iterator<Item = f64> + 'a {
        let (zs, _, nv) = self.parts();
        std::iter::repeat_n(0.0, zs.len()).chain(nv.iter().copied())
    }
}

/// One step and link of a batch: its twist, pose and candidate set.
#[derive(Default)]
struct Slot {
    twist: Twist,
    pose: Isometry3<f64>,
    cands: Candidates,
    err: Option<anyhow::Error>,
}

/// Kinematics of step `k` for every link: its pose and body twist (eq. 5).
#[allow(clippy::too_many_arguments)]
fn step_kinematics(
    m: &Model,
    data: &mut Data,
    p: &Prepared,
    series: &Series,
    qd: &[f64],
    base: &Option<Vec<BaseState>>,
    k: usize,
    slots: &mut [Slot],
) -> Result<()> {
    let nq = m.nq();
    let b = base.as_ref().and_then(|b| b[k].as_ref().ok().copied());
    let (qk, qdk) = (&series.q[k * nq..(k + 1) * nq], &qd[k * nq..(k + 1) * nq]);
    for ((id, _), slot) in p.links.iter().zip(slots.iter_mut()) {
        slot.twist = link_twist(
            m,
            data,
            *id,
            qk,
            qdk,
            b.as_ref().map(|b| &b.0),
            b.as_ref().map(|b| &b.1),
        )?;
        slot.pose = data.link_pose(m, *id);
    }
    Ok(())
}
