//! The whole spatial pipeline: joint states to a world-frame contact
//! estimate per step (Sec. VI-B).

use nalgebra::{Isometry3, Point3, Vector3};

use super::impact::FLAG_DROPOUT;
use super::velocity::{Candidates, LocalizerOptions, MotionStatus, VelocityLocalizer};
use crate::filter::{FilterOptions, ParticleFilter, WorldCandidates};
use crate::geometry::{Surface, SurfaceProjector};
use crate::kinematics::{Data, forward_kinematics, link_twist_in};
use crate::model::{LinkId, Model};
use crate::spatial::Twist;
use crate::{Error, Result};

/// How long (s) before a contact flag rises its impact is looked for in the
/// twists ([`SpatialLocalizer::localize_series_timed`]).
pub const IMPACT_LOOKBACK: f64 = 0.06;
/// How long (s) after a contact flag rises its impact may still come.
pub const IMPACT_LEAD: f64 = 0.04;

/// Joint states to a contact estimate in the world, for one link: the link
/// twist from kinematics (eq. 5), the exact candidate curve of the velocity
/// constraint (eq. 8, with eq. 9 at first contact), mapped to the world, and
/// a particle filter that collapses the curves over time.
#[derive(Clone, Debug)]
pub struct SpatialLocalizer {
    localizer: VelocityLocalizer,
    link: LinkId,
    filter_options: FilterOptions,
    projector: Option<SurfaceProjector>,
}

impl SpatialLocalizer {
    /// A localizer for `link` over `surface`. `filter_options` of `None`
    /// chooses defaults from the surface
    /// ([`SpatialLocalizer::default_filter_options`]).
    pub fn new(
        surface: Surface,
        link: LinkId,
        filter_options: Option<FilterOptions>,
    ) -> Result<Self> {
        let fo = match filter_options {
            Some(f) => f,
            None => Self::default_filter_options(&surface),
        };
        ParticleFilter::new(fo)?;
        Ok(Self {
            localizer: VelocityLocalizer::new(surface, LocalizerOptions::default())?,
            link,
            filter_options: fo,
            projector: None,
        })
    }

    /// With `on`, every step also moves the particles onto the link's
    /// surface at its current pose (the contact is on it), through a
    /// [`SurfaceProjector`]; this removes the cloud's spread off the
    /// surface, which the candidate curves (on it) otherwise only bound by
    /// the measurement noise. Particles whose nearest surface point is on a
    /// convex edge or rim are left in place: projecting them would gather
    /// the wedge of space around the edge onto it and favour edge modes.
    /// Errors when the surface cannot be projected onto. Off by default.
    pub fn with_projection(mut self, on: bool) -> Result<Self> {
        self.projector = if on {
            Some(SurfaceProjector::new(self.localizer.surface())?)
        } else {
            None
        };
        Ok(self)
    }

    /// Whether particles are projected onto the surface each step.
    pub fn projects(&self) -> bool {
        self.projector.is_some()
    }

    /// The defaults [`SpatialLocalizer::new`] uses for `surface` of radius
    /// `R` (the largest distance of a sample from the link origin):
    /// `measurement_std = 1e-3 R` within `[20 um, 1 mm]`, `motion_std` a
    /// fifth of it per step, 2000 particles.
    ///
    /// Why so small: the candidate curves are exact zero sets, so their
    /// error is the velocity error divided by the angular speed, not the
    /// sample spacing; and a contact is told from the other points of the
    /// curve only by how far they drift from it, which in the 50 ms after an
    /// impact is tens of micrometres for points a few millimetres away
    /// (`R (1 - cos theta) |w| t` near a pivot). With noisy velocities raise
    /// `measurement_std` to the curve's real error.
    pub fn default_filter_options(surface: &Surface) -> FilterOptions {
        let me = (1e-3 * surface.radius()).clamp(2e-5, 1e-3);
        FilterOptions {
            measurement_std: me,
            motion_std: 0.2 * me,
            ..Default::default()
        }
    }

    /// The filter options in use.
    pub fn filter_options(&self) -> &FilterOptions {
        &self.filter_options
    }

    /// Runs the pipeline over `T` steps: `qs`, `qds` row-major `(T, nq)`,
    /// `in_contact` `(T,)`, optional base poses and base body twists (floating
    /// base). Returns one world-frame estimate per step (`None` outside
    /// contact or before the filter could start). Without sample times the
    /// flag's timing is trusted; see
    /// [`SpatialLocalizer::localize_series_timed`].
    ///
    /// Runs on the current rayon pool ([`crate::on_pool`]: from a thread
    /// outside any pool, the whole series moves onto the global pool at
    /// once, rather than each filter step handing its work over).
    #[allow(clippy::too_many_arguments)]
    pub fn localize_series(
        &self,
        model: &Model,
        qs: &[f64],
        qds: &[f64],
        in_contact: &[bool],
        base_poses: Option<&[Isometry3<f64>]>,
        base_twists: Option<&[Twist]>,
    ) -> Result<Vec<Option<Vector3<f64>>>> {
        self.localize_series_timed(model, qs, qds, in_contact, None, base_poses, base_twists)
    }

    /// [`SpatialLocalizer::localize_series`] with sample times `t` (s,
    /// increasing), which let it find each contact's impact in the twists
    /// ([`super::impact`]) within [`IMPACT_LOOKBACK`] before the flag rises
    /// and [`IMPACT_LEAD`] after: eq. 9's twist is the one before the
    /// impact, not before the flag (a flag that lags would test the sign
    /// on a twist already in contact, and keep the wrong side of the
    /// curve), and the filter starts at the impact when the flag is late.
    /// A drop of the flag of at most [`FLAG_DROPOUT`] inside a contact is
    /// bridged: the filter steps on through it. Estimates are still given
    /// only where the flag is set.
    #[allow(clippy::too_many_arguments)]
    pub fn localize_series_timed(
        &self,
        model: &Model,
        qs: &[f64],
        qds: &[f64],
        in_contact: &[bool],
        t: Option<&[f64]>,
        base_poses: Option<&[Isometry3<f64>]>,
        base_twists: Option<&[Twist]>,
    ) -> Result<Vec<Option<Vector3<f64>>>> {
        crate::on_pool(|| {
            let nq = model.nq();
            let n = in_contact.len();
            if qs.len() != n * nq || qds.len() != n * nq {
                return Err(Error::dim(
                    "q, qd",
                    format!("shape ({n}, {nq}) each, one row per in_contact flag"),
                    format!("{} and {} values", qs.len(), qds.len()),
                ));
            }
            for (what, m) in [
                ("base_poses", base_poses.map(|b| b.len())),
                ("base_twists", base_twists.map(|b| b.len())),
            ] {
                if let Some(m) = m {
                    if m != n {
                        return Err(Error::dim(what, format!("{n} entries"), m));
                    }
                }
            }
            if let Some(t) = t {
                if t.len() != n {
                    return Err(Error::dim("t", format!("{n} times"), t.len()));
                }
                crate::error::check_times("t", t)?;
            }
            // Kinematics of every step first: the impact may lie before
            // the flag.
            let mut data = Data::new(model);
            let mut tws = Vec::with_capacity(n);
            let mut poses = Vec::with_capacity(n);
            for k in 0..n {
                let q = &qs[k * nq..(k + 1) * nq];
                let qd = &qds[k * nq..(k + 1) * nq];
                let row = |e: Error| match e {
                    Error::NonFinite { what, index, value } => Error::NonFinite {
                        what: format!("{what} at step {k}"),
                        index,
                        value,
                    },
                    e => e,
                };
                forward_kinematics(model, &mut data, q, base_poses.map(|b| &b[k])).map_err(row)?;
                tws.push(
                    link_twist_in(model, &mut data, self.link, qd, base_twists.map(|b| &b[k]))
                        .map_err(row)?,
                );
                poses.push(data.link_pose(model, self.link));
            }
            // Each contact's first filtered step: its impact when times
            // are known and one stands out, else the flag's rise.
            let mut start = vec![false; n];
            let mut run = vec![false; n];
            let r = self.localizer.surface().radius();
            let mut scratch = Vec::new();
            // Flicker bridged when times are known: a drop of the flag
            // within one contact does not start a new one.
            let held = match t {
                Some(t) => super::impact::bridge_dropouts(in_contact, t, FLAG_DROPOUT),
                None => in_contact.to_vec(),
            };
            let mut k = 0;
            let mut prev_end = 0;
            while k < n {
                if !held[k] {
                    k += 1;
                    continue;
                }
                let mut e = k;
                while e < n && held[e] {
                    e += 1;
                }
                let mut s0 = k;
                if let Some(t) = t {
                    // Before the flag (a flag that lags) the latest standing
                    // jump; after it (a flag that leads) the first, when
                    // that is far larger than any before.
                    let lo = t
                        .partition_point(|&x| x < t[k] - IMPACT_LOOKBACK)
                        .max(prev_end);
                    let hi = t.partition_point(|&x| x <= t[k] + IMPACT_LEAD).min(e);
                    let at = |i: usize| (t[i], &tws[i]);
                    let (back, bmax) = super::impact::find_impact(r, lo, k + 1, at, &mut scratch);
                    let (fwd, fmax) =
                        super::impact::find_impact_by(r, k + 1, hi, at, &mut scratch, false);
                    // A run of jumps through the flag's step is one impact,
                    // found from before.
                    let through = back.is_some()
                        && k + 1 < n
                        && super::impact::jump_rate(r, at(k), at(k + 1)) >= 0.5 * bmax;
                    match (back, fwd) {
                        (_, Some(j)) if fmax > 2.0 * bmax && !through => s0 = j,
                        (Some(j), _) => s0 = j,
                        _ => {}
                    }
                }
                start[s0] = true;
                for x in &mut run[s0..e] {
                    *x = true;
                }
                prev_end = e;
                k = e;
            }
            let mut filter = ParticleFilter::new(self.filter_options)?;
            let mut cands = Candidates::default();
            let mut set = WorldCandidates::default();
            let mut before: Option<Twist> = None;
            let mut prev_pose: Option<Isometry3<f64>> = None;
            let mut active = false;
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let (tw, pose) = (tws[k], poses[k]);
                if start[k] {
                    before = if k > 0 { Some(tws[k - 1]) } else { None };
                    active = false;
                }
                if !run[k] {
                    active = false;
                    prev_pose = Some(pose);
                    out.push(None);
                    continue;
                }
                // Eq. 9 holds for the material point struck at impact, which
                // a stationary contact keeps. The first samples after impact
                // still carry the motion from before it, so the test is
                // applied to every set of the contact, not only the first
                // (measured better on the Fig. 10 scenes than dropping it
                // once the filter has converged). A contact that slides far
                // from where it struck may leave the region eq. 9 allows: use
                // the filter directly for those.
                self.localizer
                    .candidates_into(&tw, before.as_ref(), None, &mut cands)?;
                set.clear();
                if cands.status == MotionStatus::Ok {
                    set.points.extend(
                        cands
                            .zero_set
                            .points
                            .iter()
                            .map(|p| (pose * Point3::from(*p)).coords),
                    );
                    set.segments.extend_from_slice(&cands.zero_set.segments);
                }
                if !active {
                    if !set.points.is_empty() {
                        filter.reset(&set)?;
                        active = true;
                    }
                } else {
                    let motion = prev_pose.map(|p0| pose * p0.inverse());
                    filter.step(&set, motion.as_ref())?;
                }
                if let (true, Some(pj)) = (active, &self.projector) {
                    // Only onto faces: particles whose nearest surface point
                    // is on an edge or rim stay where they are.
                    filter.project_particles(|x| {
                        let local = pose.inverse_transform_point(&Point3::from(*x));
                        match pj.closest_point_on_face(&local.coords) {
                            Some(q) => (pose * Point3::from(q)).coords,
                            None => *x,
                        }
                    });
                }
                prev_pose = Some(pose);
                // The heaviest mode: a pivot leaves minor modes at the other
                // points whose normal line passes through the contact.
                let radius = 3.0 * self.filter_options.measurement_std;
                out.push(if active && in_contact[k] {
                    filter.modes(radius, 0.0).first().map(|m| m.0)
                } else {
                    None
                });
            }
            Ok(out)
        })
    }

    /// The velocity localizer.
    pub fn localizer(&self) -> &VelocityLocalizer {
        &self.localizer
    }

    /// The link.
    pub fn link(&self) -> LinkId {
        self.link
    }
}
