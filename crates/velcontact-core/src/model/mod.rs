//! Robot models read from URDF: a read-only kinematic tree.
//!
//! A [`Model`] is built once, never changes while it is used, and is shared
//! freely between threads (`Model: Send + Sync`); the per-call scratch lives
//! in a [`Data`](crate::kinematics::Data) (Pinocchio's Model/Data split).
//!
//! # Structure
//! * **Bodies** are the rigid groups of links that move together: body 0 is
//!   the root (the base), and each movable joint `j` moves body `j + 1`.
//!   Joints are stored parents first, so one forward pass computes every pose.
//! * **Links** are the URDF's links. Links attached by fixed joints are merged
//!   into their parent's body and kept as named frames with a fixed
//!   placement in that body.
//! * **Configuration** `q` holds one entry per movable, non-mimic joint, in
//!   URDF document order ([`Model::joint_names`]); `qd` has the same layout
//!   (`nq == nv`: a continuous joint takes one angle). Mimic joints follow
//!   their leader: `theta = multiplier * q[leader] + offset`.
//! * **Floating base**: with [`LoadOptions::floating_base`] the root moves
//!   freely; its pose `H_world,base` and body twist are given separately to
//!   the kinematics functions rather than stored in `q`.

mod collision;
mod joint;
mod loops;
mod urdf;

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::Isometry3;

pub use collision::{CollisionElement, CollisionShape, Inertial, MeshResolver, PACKAGE_PATH_ENV};
pub use joint::{Joint, JointCoordinate, JointKind, JointLimits};
pub use loops::LoopClosure;

use crate::error::closest_names;
use crate::{Error, Result};

/// Options for loading a URDF.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Treat the root link as a free-flying base.
    pub floating_base: bool,
    /// Directories searched for `package://` meshes (see [`MeshResolver`]).
    pub package_dirs: Vec<PathBuf>,
    /// Directory relative mesh paths are resolved against. Set automatically
    /// by [`Model::from_urdf_file`]; defaults to the working directory for
    /// [`Model::from_urdf_str`].
    pub base_dir: Option<PathBuf>,
}

/// A URDF link, kept as a named frame of its body.
#[derive(Clone, Debug)]
pub struct Link {
    /// The URDF link name.
    pub name: String,
    /// The body the link belongs to (0 is the root body).
    pub body: usize,
    /// `H_body,link`: the link frame in its body's frame (identity unless
    /// the link hangs from a fixed joint).
    pub placement: Isometry3<f64>,
    /// The URDF joint whose child this link is (`None` for the root).
    pub parent_joint: Option<String>,
    /// Collision elements, with origins in the link frame.
    pub collisions: Vec<CollisionElement>,
    /// Mass properties, if the URDF gives them.
    pub inertial: Option<Inertial>,
}

/// A robot's kinematic tree, read-only once built. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct Model {
    pub(crate) name: String,
    pub(crate) floating_base: bool,
    pub(crate) joints: Vec<Joint>,
    pub(crate) links: Vec<Link>,
    pub(crate) link_index: HashMap<String, usize>,
    pub(crate) joint_index: HashMap<String, usize>,
    pub(crate) fixed_joints: Vec<String>,
    /// For each entry of `q`, the joint index that owns it.
    pub(crate) q_joints: Vec<usize>,
    pub(crate) q_names: Vec<String>,
    pub(crate) resolver: MeshResolver,
    pub(crate) loops: Vec<LoopClosure>,
    /// Indices in `q` of the joints solved by the loop closures.
    pub(crate) passive: Vec<usize>,
    /// Spatial inertia of each body about its frame origin, in its frame,
    /// by its parameters (see [`Model::body_inertia`]).
    pub(crate) inertias: Vec<crate::spatial::Inertia>,
}

/// Index of a link in a [`Model`], from [`Model::link_id`]. Looking a name
/// up once and using the id in the loop avoids a hash per call.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LinkId(pub(crate) usize);

impl LinkId {
    /// The index into [`Model::links`].
    pub fn index(self) -> usize {
        self.0
    }
}

impl Model {
    /// Loads a URDF file. Mesh files are not read here.
    ///
    /// Errors: [`Error::Io`] (a missing file has kind `NotFound`),
    /// [`Error::Urdf`] naming the file and the element at fault.
    pub fn from_urdf_file(
        path: impl AsRef<std::path::Path>,
        options: &LoadOptions,
    ) -> Result<Self> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut options = options.clone();
        if options.base_dir.is_none() {
            options.base_dir = path.parent().map(|p| {
                if p.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    p.to_path_buf()
                }
            });
        }
        urdf::build(&xml, &path.display().to_string(), &options)
    }

    /// Loads a URDF document held in a string.
    pub fn from_urdf_str(xml: &str, options: &LoadOptions) -> Result<Self> {
        urdf::build(xml, "<string>", options)
    }

    /// The robot's name (URDF `<robot name>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether the root is a free-flying base.
    pub fn is_floating_base(&self) -> bool {
        self.floating_base
    }

    /// Length of `q`: movable, non-mimic joints.
    pub fn nq(&self) -> usize {
        self.q_names.len()
    }

    /// Length of `qd`; equal to [`Model::nq`].
    pub fn nv(&self) -> usize {
        self.q_names.len()
    }

    /// Number of bodies, the root included.
    pub fn num_bodies(&self) -> usize {
        self.joints.len() + 1
    }

    /// Names of the entries of `q`, in order (URDF document order, mimic
    /// joints excluded).
    pub fn joint_names(&self) -> &[String] {
        &self.q_names
    }

    /// Every movable joint, mimics included, parents first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Every link, in URDF document order.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Names of the links, in URDF document order.
    pub fn link_names(&self) -> impl Iterator<Item = &str> {
        self.links.iter().map(|l| l.name.as_str())
    }

    /// The root link (the base).
    pub fn root_link(&self) -> &Link {
        self.links
            .iter()
            .find(|l| l.parent_joint.is_none())
            .unwrap_or(&self.links[0])
    }

    /// Looks a link up by name; [`Error::UnknownLink`] with the closest
    /// names otherwise.
    pub fn link_id(&self, name: &str) -> Result<LinkId> {
        self.link_index
            .get(name)
            .map(|&i| LinkId(i))
            .ok_or_else(|| Error::UnknownLink {
                name: name.to_string(),
                suggestions: closest_names(name, self.link_names()),
            })
    }

    /// The link of an id. An id is only valid for the model that gave it
    /// (it indexes [`Model::links`]); another model's may panic.
    pub fn link(&self, id: LinkId) -> &Link {
        &self.links[id.0]
    }

    /// The name of the link of an id: the inverse of [`Model::link_id`],
    /// for the link a [`crate::estimator::ContactEstimate`] names by id.
    pub fn link_name(&self, id: LinkId) -> &str {
        &self.links[id.0].name
    }

    /// Looks a movable joint (mimics included) up by name;
    /// [`Error::UnknownJoint`] with the closest names otherwise. A fixed
    /// joint's name gives an error saying it is fixed.
    pub fn joint(&self, name: &str) -> Result<&Joint> {
        if let Some(&j) = self.joint_index.get(name) {
            return Ok(&self.joints[j]);
        }
        if self.fixed_joints.iter().any(|f| f == name) {
            return Err(Error::InvalidArgument {
                what: format!("joint '{name}'"),
                expected: "a movable joint".into(),
                got: "a fixed joint (merged into its parent link)".into(),
            });
        }
        Err(Error::UnknownJoint {
            name: name.to_string(),
            suggestions: closest_names(name, self.joints.iter().map(|j| j.name.as_str())),
        })
    }

    /// The index in `q` of a non-mimic movable joint.
    pub fn q_index(&self, name: &str) -> Result<usize> {
        match &self.joint(name)?.coordinate {
            JointCoordinate::Independent { index } => Ok(*index),
            JointCoordinate::Mimic { leader, .. } => Err(Error::InvalidArgument {
                what: format!("joint '{name}'"),
                expected: "a joint with its own entry in q".into(),
                got: format!("a mimic joint following '{leader}'"),
            }),
        }
    }

    /// Position limits per entry of `q`: `(lower, upper)`, infinite where the
    /// URDF gives none.
    pub fn position_limits(&self) -> Vec<(f64, f64)> {
        self.q_joints
            .iter()
            .map(|&j| (self.joints[j].limits.lower, self.joints[j].limits.upper))
            .collect()
    }

    /// Resolves a collision mesh filename of `link` against the package
    /// directories, the URDF's directory and the environment; the error names
    /// every place searched.
    pub fn resolve_mesh(&self, link: &str, filename: &str) -> Result<PathBuf> {
        self.resolver.resolve(link, filename)
    }

    /// The resolver used by [`Model::resolve_mesh`].
    pub fn mesh_resolver(&self) -> &MeshResolver {
        &self.resolver
    }

    /// The loop closures declared on the model.
    pub fn loop_closures(&self) -> &[LoopClosure] {
        &self.loops
    }

    /// Indices in `q` of the passive joints that the loop closures solve.
    pub fn passive_joints(&self) -> &[usize] {
        &self.passive
    }

    /// The spatial inertia of body `b` about its frame origin, in its frame,
    /// for twists ordered `[v; w]`: `M = [[m I, -m hat(c)], [m hat(c), I_o]]`
    /// with `c` the centre of mass and `I_o = R I_c R^T + m (|c|^2 I - c c^T)`
    /// the rotational inertia about the origin, summed over the body's links.
    /// Kinetic energy is `V^T M V / 2`. As the 6x6 matrix; the model keeps
    /// the ten parameters ([`Model::inertia`]).
    pub fn body_inertia(&self, b: usize) -> nalgebra::Matrix6<f64> {
        self.inertias[b].to_matrix()
    }

    /// The spatial inertia of body `b` by its parameters (mass, first
    /// moment, rotational inertia about the body frame's origin).
    pub fn inertia(&self, b: usize) -> &crate::spatial::Inertia {
        &self.inertias[b]
    }

    /// Joints that move nothing with mass: every body beyond them has zero
    /// mass and inertia (a URDF without `<inertial>` on its last links), so
    /// their row and column of the mass matrix vanish and the dynamics
    /// (the momentum observer, the torque method) are singular there. The
    /// bindings warn with these names where the dynamics are used.
    pub fn massless_joints(&self) -> Vec<&str> {
        let nb = self.num_bodies();
        let mut parent = vec![usize::MAX; nb];
        for j in &self.joints {
            if j.child_body < nb {
                parent[j.child_body] = j.parent_body;
            }
        }
        // Each body's inertia added to itself and every ancestor.
        let mut subtree = vec![0.0f64; nb];
        for b in 0..nb {
            let i = &self.inertias[b];
            let w = i.m.abs() + i.h.abs().sum() + i.io.abs().sum();
            let mut c = b;
            let mut guard = 0;
            while c < nb && guard <= nb {
                subtree[c] += w;
                c = parent[c];
                guard += 1;
            }
        }
        self.joints
            .iter()
            .filter(|j| j.child_body < nb && subtree[j.child_body] == 0.0)
            .map(|j| j.name.as_str())
            .collect()
    }

    /// A copy with every link's mass and inertia scaled by `mass_scale[b]`
    /// per body (for inertial-noise studies); errors on a wrong length.
    pub fn with_scaled_inertia(&self, mass_scale: &[f64]) -> Result<Model> {
        crate::error::check_len("mass_scale", mass_scale, self.num_bodies())?;
        crate::error::check_finite("mass_scale", mass_scale)?;
        let mut m = self.clone();
        for (i, s) in mass_scale.iter().enumerate() {
            let b = &mut m.inertias[i];
            (b.m, b.h, b.io) = (b.m * *s, b.h * *s, b.io * *s);
        }
        Ok(m)
    }

    /// Checks that `q`-shaped input has length `nq` and finite values.
    pub(crate) fn check_q(&self, what: &str, q: &[f64]) -> Result<()> {
        crate::error::check_len(what, q, self.nq())?;
        crate::error::check_finite(what, q)
    }
}
