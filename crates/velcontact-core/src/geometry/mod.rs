//! Link surfaces: samples of a link's collision geometry in the link frame,
//! with outward normals and the precomputed rows `a = [n; c x n]`.
//!
//! A [`Surface`] is what Algorithm 1 reads: for a link body twist
//! `V = [v; w]` the normal velocity of sample `i` is `c_n = a_i . V`
//! (eq. 7, rewritten; see `docs/ERRATA.md`). It also keeps
//! the exact geometry as [`Piece`]s (flat triangles, segments, edges,
//! spheres, cylinders), from which the exact zero set of `c_n` is extracted
//! independently of the sampling (see [`crate::localize`]).
//!
//! # Samples
//! * **Faces** carry one normal.
//! * **Edges and corners** of boxes, cylinder rims and sharp mesh edges carry a
//!   *cone* of normals (the normals of the faces that meet there): a point
//!   there is a candidate when some normal of its cone has zero normal
//!   velocity, that is when `min_k a_k . V <= 0 <= max_k a_k . V`.
//!
//! Primitives are sampled on their true surface with true normals (no
//! facets); meshes with face normals or smoothed vertex normals.
//!
//! # Why not parry's shapes
//! The shapes are built from the URDF collision elements directly (boxes,
//! cylinders, spheres, capsules, and meshes read with `mesh-loader` and
//! welded), not through parry's, though parry is the obvious candidate. What the method
//! needs of a shape is its exact pieces: faces, edges with the normals of
//! both faces that meet there, cylinder sides with their true normals, for
//! the cone test and the exact zero sets. Parry's shapes do not give these
//! as such (its `feature_normal_at_point` returns none on cylinders and
//! capsules, and a face normal on mesh edges and vertices), it has no mesh
//! loader, and since 0.26 its math types are glam's, to and from which
//! every call would convert. A stack that already holds its shapes as
//! parry's builds surfaces from them with the `parry` feature
//! (`Surface::from_parry_shape`), an input path that maps each shape onto
//! the URDF element of the same geometry. The particle filter's index is a grid rather
//! than parry's BVH for a measured reason of its own (see
//! [`crate::filter`]).

mod build;
mod mesh;
mod motion_span;
mod neighbors;
mod observability;
#[cfg(feature = "parry")]
mod parry;
mod pieces;
mod project;
mod restrict;
mod restriction;
mod sampling;
mod surface;
mod surface_builder;

mod bounds;
mod cones;
mod face_blocks;
pub(crate) mod kernels;
mod piece_rows;

#[cfg(test)]
pub(crate) use mesh::octahedron;
pub use mesh::{TriMesh, load_mesh};
pub use motion_span::OBSERVABLE_TOL;
pub use pieces::Piece;
pub use project::{MAX_PROJECTION_PIECES, SurfaceProjector};
pub use restriction::Restriction;
pub use sampling::{SamplingMode, SamplingOptions};
pub use surface::{SampleKind, Surface, SurfaceStats};

/// Internals shared with `localize`.
pub(crate) mod surface_internals {
    pub(crate) use super::bounds::{BLOCK, block_bound, block_live};
}
