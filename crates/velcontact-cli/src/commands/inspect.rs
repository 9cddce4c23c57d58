//! `velcontact inspect`: a URDF summary, and a link's pose and twist.

use std::path::PathBuf;

use anyhow::{Context, Result};
use velcontact_core::kinematics::{Data, link_twist};
use velcontact_core::model::{CollisionShape, LoadOptions, Model};

/// Arguments of `velcontact inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// The URDF file.
    urdf: PathBuf,
    /// Treat the root link as a floating base.
    #[arg(long)]
    floating_base: bool,
    /// Directories searched for `package://` meshes (repeatable).
    #[arg(long = "package-dir")]
    package_dirs: Vec<PathBuf>,
    /// A link whose pose and body twist to print.
    #[arg(long)]
    link: Option<String>,
    /// Joint positions, comma-separated in `q` order (default zeros).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q: Option<Vec<f64>>,
    /// Joint velocities, comma-separated in `q` order (default zeros).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qd: Option<Vec<f64>>,
}

fn shape(s: &CollisionShape) -> String {
    match s {
        CollisionShape::Box { size } => {
            format!("box {:.4} x {:.4} x {:.4}", size.x, size.y, size.z)
        }
        CollisionShape::Cylinder { radius, length } => {
            format!("cylinder r={radius:.4} l={length:.4}")
        }
        CollisionShape::Sphere { radius } => format!("sphere r={radius:.4}"),
        CollisionShape::Capsule { radius, length } => {
            format!("capsule r={radius:.4} l={length:.4}")
        }
        CollisionShape::Mesh { filename, .. } => format!("mesh {filename}"),
    }
}

/// Resolves and loads every collision mesh, so that a URDF that
/// `inspect` passes also gives every link a surface in `localize`: each
/// mesh that fails is listed on standard error with its link and why, and
/// the command exits 3 (done, some input unusable), after the summary,
/// which needs no mesh. Returns whether one failed.
fn check_meshes(model: &Model) -> bool {
    let mut count = 0;
    let mut failed = Vec::new();
    for l in model.links() {
        for c in &l.collisions {
            if let CollisionShape::Mesh { filename, scale } = &c.shape {
                count += 1;
                let loaded = model
                    .resolve_mesh(&l.name, filename)
                    .and_then(|path| velcontact_core::geometry::load_mesh(&path, scale));
                if let Err(e) = loaded {
                    failed.push(format!("  {e}"));
                }
            }
        }
    }
    if !failed.is_empty() {
        eprintln!(
            "velcontact: {} of {count} collision meshes cannot be loaded, so those links have no surface to localize on (pass --package-dir for `package://` paths):\n{}",
            failed.len(),
            failed.join("\n")
        );
        return true;
    }
    if count > 0 {
        println!("meshes: all {count} collision meshes found and loaded");
    }
    false
}

/// Prints the summary; returns whether a collision mesh could not be
/// loaded (exit code 3).
pub fn run(args: &Args) -> Result<bool> {
    let opts = LoadOptions {
        floating_base: args.floating_base,
        package_dirs: args.package_dirs.clone(),
        base_dir: None,
    };
    let model = Model::from_urdf_file(&args.urdf, &opts)?;
    let link_id = args.link.as_deref().map(|l| model.link_id(l)).transpose()?;
    println!(
        "robot '{}': nq = {}, {} links, root '{}'{}",
        model.name(),
        model.nq(),
        model.links().len(),
        model.root_link().name,
        if model.is_floating_base() {
            " (floating)"
        } else {
            ""
        }
    );
    println!("joints (q order):");
    for (i, (name, (lo, hi))) in model
        .joint_names()
        .iter()
        .zip(model.position_limits())
        .enumerate()
    {
        let j = model.joint(name)?;
        println!("  {i:>3} {name:<28} {:?} [{lo}, {hi}]", j.kind);
    }
    println!("links:");
    for l in model.links() {
        let geo: Vec<String> = l.collisions.iter().map(|c| shape(&c.shape)).collect();
        println!(
            "  {:<28} body {:>3}  {}",
            l.name,
            l.body,
            if geo.is_empty() {
                "-".into()
            } else {
                geo.join(", ")
            }
        );
    }
    if let (Some(link), Some(id)) = (&args.link, link_id) {
        let q = args.q.clone().unwrap_or_else(|| vec![0.0; model.nq()]);
        let qd = args.qd.clone().unwrap_or_else(|| vec![0.0; model.nv()]);
        let mut data = Data::new(&model);
        let tw = link_twist(&model, &mut data, id, &q, &qd, None, None).context("--q/--qd")?;
        let h = data.link_pose(&model, id).to_homogeneous();
        println!("pose of '{link}' (world from link):");
        for r in 0..4 {
            println!(
                "  [{:>10.6} {:>10.6} {:>10.6} {:>10.6}]",
                h[(r, 0)],
                h[(r, 1)],
                h[(r, 2)],
                h[(r, 3)]
            );
        }
        let v = tw.to_vector();
        println!(
            "body twist [v; w] of '{link}': [{:.6}, {:.6}, {:.6}; {:.6}, {:.6}, {:.6}]",
            v[0], v[1], v[2], v[3], v[4], v[5]
        );
    }
    Ok(check_meshes(&model))
}
