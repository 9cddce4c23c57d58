//! Collision geometry as the URDF describes it, and mesh path resolution.
//!
//! Only `<collision>` elements are kept; visual meshes are never needed.
//! Mesh files are resolved lazily by [`Model::resolve_mesh`](super::Model::resolve_mesh):
//! a robot whose meshes are not installed still loads for kinematics.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::{Error, Result};

/// The environment variable read for package directories (`:`-separated on
/// Unix, `;` on Windows), searched after the directories given in code.
pub const PACKAGE_PATH_ENV: &str = "VELCONTACT_PACKAGE_PATH";

/// A collision shape, in the units and axes of the URDF (m).
#[derive(Clone, Debug, PartialEq)]
pub enum CollisionShape {
    /// A box centred on its frame with full side lengths `size` (URDF `size`,
    /// not half extents).
    Box {
        /// Full extents along x, y, z.
        size: Vector3<f64>,
    },
    /// A cylinder centred on its frame, axis along +z (URDF convention).
    Cylinder {
        /// Radius.
        radius: f64,
        /// Full length along z.
        length: f64,
    },
    /// A sphere centred on its frame.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A capsule centred on its frame, axis along +z; `length` is the
    /// cylindrical part, without the two hemispherical caps.
    Capsule {
        /// Radius.
        radius: f64,
        /// Length of the cylindrical part along z.
        length: f64,
    },
    /// A mesh file, scaled per axis.
    Mesh {
        /// The filename as written (`package://`, `file://`, absolute or
        /// relative to the URDF's directory).
        filename: String,
        /// Scale per axis (URDF default `1 1 1`).
        scale: Vector3<f64>,
    },
}

/// One `<collision>` element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionElement {
    /// The element's `name` attribute, if any.
    pub name: Option<String>,
    /// `H_link,geometry`: the element's `<origin>` in the link frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub shape: CollisionShape,
}

/// Mass properties of a link, from its `<inertial>` element.
#[derive(Clone, Debug, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// `H_link,com`: the centre of mass and the inertia axes in the link frame.
    pub origin: Isometry3<f64>,
    /// Inertia about the centre of mass in the `origin` axes (kg m^2).
    pub inertia: Matrix3<f64>,
}

/// Resolves mesh filenames against package directories.
#[derive(Clone, Debug, Default)]
pub struct MeshResolver {
    /// Directory of the URDF file, for relative paths.
    pub base_dir: Option<PathBuf>,
    /// Directories to search for `package://NAME/...`: a directory either
    /// contains `NAME/` or is itself named `NAME`.
    pub package_dirs: Vec<PathBuf>,
}

impl MeshResolver {
    /// All package directories: those given, then those of
    /// [`PACKAGE_PATH_ENV`], then `ROS_PACKAGE_PATH` (ROS 1: folders that
    /// hold packages; searched one level deep, not crawled).
    fn all_package_dirs(&self) -> Vec<PathBuf> {
        let mut dirs = self.package_dirs.clone();
        for var in [PACKAGE_PATH_ENV, "ROS_PACKAGE_PATH"] {
            if let Some(v) = std::env::var_os(var) {
                dirs.extend(std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()));
            }
        }
        dirs
    }

    /// The candidate paths for `filename`, in search order. For
    /// `package://NAME/REL`: each package directory (given, then the
    /// environment's, see `all_package_dirs`) as `DIR/NAME/REL` or, when
    /// named `NAME`, `DIR/REL`; then `PREFIX/share/NAME/REL` for each prefix
    /// of `AMENT_PREFIX_PATH`, as ROS 2 installs packages; then the package
    /// the URDF lies in (the nearest folder above it named `NAME`), as
    /// `ros2 launch` would find it.
    pub fn candidates(&self, filename: &str) -> Vec<PathBuf> {
        if let Some(rest) = filename.strip_prefix("package://") {
            let (package, rel) = rest.split_once('/').unwrap_or((rest, ""));
            let mut out = Vec::new();
            for d in self.all_package_dirs() {
                out.push(d.join(package).join(rel));
                if d.file_name().is_some_and(|n| n == package) {
                    out.push(d.join(rel));
                }
            }
            // ROS 2: a package is installed as `<prefix>/share/<package>`
            // for each prefix of `AMENT_PREFIX_PATH`.
            if let Some(v) = std::env::var_os("AMENT_PREFIX_PATH") {
                for prefix in std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()) {
                    out.push(prefix.join("share").join(package).join(rel));
                }
            }
            // Last, the package the URDF itself lies in: the nearest folder
            // above it named as the package (`.../NAME/urdf/robot.urdf`).
            if let Some(base) = &self.base_dir {
                if let Some(root) = base
                    .ancestors()
                    .find(|a| a.file_name().is_some_and(|n| n == package))
                {
                    out.push(root.join(rel));
                }
            }
            out
        } else {
            let path = filename.strip_prefix("file://").unwrap_or(filename);
            let p = Path::new(path);
            if p.is_absolute() {
                vec![p.to_path_buf()]
            } else {
                match &self.base_dir {
                    Some(b) => vec![b.join(p)],
                    None => vec![
                        std::env::current_dir()
                            .map(|d| d.join(p))
                            .unwrap_or_else(|_| p.to_path_buf()),
                    ],
                }
            }
        }
    }

    /// The first existing candidate, or [`Error::MeshNotFound`] naming every
    /// place searched.
    pub fn resolve(&self, link: &str, filename: &str) -> Result<PathBuf> {
        let searched = self.candidates(filename);
        match searched.iter().find(|p| p.is_file()) {
            Some(p) => Ok(p.clone()),
            None => Err(Error::MeshNotFound {
                filename: filename.to_string(),
                link: link.to_string(),
                searched,
            }),
        }
    }
}
