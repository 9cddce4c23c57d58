//! The whole spatial pipeline: joint states to a world-frame contact
//! estimate per step (Sec. VI-B): the localizer and its options here; it
//! runs, a step at a time or over a series, in [`super::spatial_stream`].

use super::velocity::{LocalizerOptions, VelocityLocalizer};
use crate::Result;
use crate::filter::{FilterOptions, ParticleFilter};
use crate::geometry::{Surface, SurfaceProjector};
use crate::model::LinkId;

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

    /// The projector of [`SpatialLocalizer::with_projection`], if on.
    pub(super) fn projector(&self) -> Option<&SurfaceProjector> {
        self.projector.as_ref()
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

    /// The velocity localizer.
    pub fn localizer(&self) -> &VelocityLocalizer {
        &self.localizer
    }

    /// The link.
    pub fn link(&self) -> LinkId {
        self.link
    }
}
