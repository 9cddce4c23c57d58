//! Spatial contact localization: a particle filter over the candidate
//! curves (Sec. VI-B), rayon-parallel and deterministic for a seed.
//!
//! In space the velocity constraint leaves a curve of possible contact
//! points at each step; for a contact that does not move in the world the
//! curves of successive steps all pass through it. Particles live in the
//! world frame:
//!
//! * **motion** (eq. 13): `x_{t+1} ~ N(x_t, sigma_mo^2 I)` for a stationary
//!   contact; for a contact that moves over the link, particles are first
//!   carried by the link's motion (`x <- H_W,L(t+1) H_W,L(t)^-1 x`) and
//!   diffuse more; a mixture keeps both hypotheses per particle;
//! * **measurement** (eq. 14 as corrected in `docs/ERRATA.md`): a particle is
//!   scored by the candidate nearest to it,
//!   `w = max_c exp(-|c - x|^2 / (2 sigma_me^2))`, the distance taken to the
//!   candidate polyline's segments, not only its points, and capped at
//!   `4 sigma_me` (a floor on the likelihood, so that one step whose curve is
//!   off cannot wipe out the cloud). The nearest segment is found through a
//!   uniform grid of `4 sigma_me` cells rebuilt each step in reused buffers:
//!   the particles are kept grouped by cell (a stable counting sort each
//!   step; as they move little, it moves few of them), and each fixed chunk
//!   of them builds, once per cell it holds, the list of the segments that
//!   can be nearest to any point of the cell, and measures that cell's
//!   particles against it. A grid, not a BVH or a k-d tree: the index is
//!   rebuilt every step for a few hundred segments and queried by thousands
//!   of particles that crowd into a few cells, and the cap bounds every
//!   query to the cells around it (the measurement against parry's BVH and
//!   kiddo's k-d tree is in `docs/ARCHITECTURE.md`, `benches/index-compare`
//!   runs it);
//! * systematic resampling when the effective sample size falls below a
//!   fraction of the particle count.
//!
//! Every particle draws from its own stream, seeded by `(seed, step,
//! place)`, every pass runs over fixed chunks of particles, and their
//! partial results are combined in chunk order, so results are the same
//! bits for any number of threads.

mod candidates;
mod chunking;
#[allow(clippy::module_inception)]
mod filter;
mod grid;
mod group;
mod measure;
mod modes;
mod motion;
mod options;
mod resample;
mod summary;
mod workspace;

#[allow(deprecated)]
pub use candidates::CandidateSet;
pub use candidates::WorldCandidates;
pub use filter::{FilterEstimate, ParticleFilter};
pub use options::{FilterOptions, MotionModel};
pub use resample::systematic_resample;
