//! `velcontact demo`: the bundled examples: the five-bar, then the MCAP
//! example log through `velcontact localize`.

use anyhow::{Context, Result, bail};
use nalgebra::{Vector2, Vector3};
use velcontact_core::geometry::Surface;
use velcontact_core::kinematics::{Data, link_twist, solve_loop_positions, solve_loop_velocities};
use velcontact_core::localize::{
    ContactTracker, LocalizerOptions, TrackerOptions, VelocityLocalizer,
};
use velcontact_core::model::{LoadOptions, Model};
use velcontact_core::spatial::Twist;

/// The paper's five-bar (Table I), bundled in the binary.
pub const FIVEBAR_URDF: &str = include_str!("../../../../examples/fivebar/fivebar.urdf");

/// The bundled example log's folder in the source tree
/// (`examples/arm/make_log.py` writes it). The binary carries its files
/// ([`EXAMPLE_URDF`], [`EXAMPLE_MCAP`]), so `cargo install` gives a
/// working demo; this path is kept for those who named it.
pub const EXAMPLE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/arm");

/// The example's URDF, bundled in the binary.
pub const EXAMPLE_URDF: &str = include_str!("../../../../examples/arm/arm.urdf");

/// The example log, bundled in the binary (about 50 kB).
pub const EXAMPLE_MCAP: &[u8] = include_bytes!("../../../../examples/arm/arm.mcap");

/// Arguments of `velcontact demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Number of steps of the motor trajectory (at 500 Hz).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u32).range(2..=1_000_000))]
    steps: u32,
    /// Print every N-th step of the table.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// Directory of an example log to use instead of the bundled one
    /// (`arm.urdf`, `arm.mcap`, as `examples/arm/make_log.py` writes them).
    #[arg(long)]
    example_dir: Option<std::path::PathBuf>,
}

/// The example log: `velcontact localize` on the MCAP the project recorded
/// in MuJoCo, the estimates beside the ground truth stored in the log.
fn example_log(dir: &std::path::Path, shown: &str) -> Result<()> {
    use super::localize;
    let mcap = dir.join("arm.mcap");
    let args = localize::Args {
        inputs: vec![mcap.clone()],
        urdf: Some(dir.join("arm.urdf")),
        links: vec!["fore".into()],
        contact_topic: Some("/contact".into()),
        ..Default::default()
    };
    let settings = localize::Settings::resolve(&args)?;
    let prepared = localize::prepare(&settings)?;
    let name = mcap.display().to_string();
    let bytes = std::fs::read(&mcap).with_context(|| format!("reading {name}"))?;
    // The command's own path: the log streamed from its file.
    let mut rows = Vec::new();
    let outcome = crate::pipeline::file::process(&settings, &prepared, &mcap, None, |e| {
        if let crate::pipeline::file::Emit::Track(r, _, _) = e {
            rows.push(r.clone());
        }
        Ok(())
    })?;
    let truth = crate::io::mcap_scan::read_points(&bytes, "/ground_truth/contact")
        .with_context(|| format!("{}: /ground_truth/contact", mcap.display()))?;
    let truth: std::collections::BTreeMap<i64, [f64; 3]> =
        truth.into_iter().map(|(t, _, p)| (t, p)).collect();
    println!();
    println!(
        "the bundled example log {shown}: a planar arm's fore link pressed into a fixed edge and sliding along it (MuJoCo)"
    );
    println!(
        "{:>9} {:>28} {:>28} {:>9}  flag",
        "t (s)", "estimate (link frame, mm)", "MuJoCo contact (mm)", "error mm"
    );
    let t0 = rows.first().map_or(0, |r| r.t_ns);
    let mut errs = Vec::new();
    let mut shown = 0;
    // Each contact's first estimate (after a step without one): an impact.
    let mut impact: Option<i64> = None;
    let mut had = false;
    // The latest time after an impact (s) with an error over 1 mm.
    let mut settle = 0.0f64;
    let mut impacts = 0;
    for r in &rows {
        let (Some(e), Some(g)) = (r.local, truth.get(&r.t_ns)) else {
            had = false;
            continue;
        };
        if !had {
            impact = Some(r.t_ns);
            impacts += 1;
        }
        had = true;
        let since = impact.map_or(0.0, |i| (r.t_ns - i) as f64 * 1e-9);
        // In the plane of motion: the estimate sits on the link's mid-plane.
        let err = ((e.x - g[0]).powi(2) + (e.y - g[1]).powi(2)).sqrt();
        if err > 1e-3 {
            settle = settle.max(since);
        }
        errs.push(err);
        // Every 40th estimate, and each impact's first.
        if errs.len() % 40 == 1 || since == 0.0 {
            shown += 1;
            println!(
                "{:>9.3} {:>9.2} {:>8.2} {:>8.2} {:>9.2} {:>8.2} {:>8.2} {:>9.3}  {}{}",
                (r.t_ns - t0) as f64 * 1e-9,
                e.x * 1e3,
                e.y * 1e3,
                e.z * 1e3,
                g[0] * 1e3,
                g[1] * 1e3,
                g[2] * 1e3,
                err * 1e3,
                r.flag.name(),
                if since == 0.0 { " (impact)" } else { "" }
            );
        }
    }
    if errs.is_empty() || shown == 0 {
        bail!("{}: no estimate matched the ground truth", mcap.display());
    }
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    println!(
        "{} steps, {} estimates; median error {:.3} mm, 90th percentile {:.3} mm",
        outcome.steps,
        errs.len(),
        median * 1e3,
        errs[errs.len() * 9 / 10] * 1e3
    );
    println!(
        "the errors over 1 mm all fall within {:.0} ms of one of the {impacts} impacts: MuJoCo's soft contact \
         is still sinking in, so the touching point's normal velocity is not yet zero (the velocity constraint \
         holds in sustained contact)",
        settle * 1e3
    );
    if median > 1e-3 {
        bail!(
            "example log: median error {:.3} mm, expected under 1 mm",
            median * 1e3
        );
    }
    println!("ok: the contacts in the example log agree with MuJoCo's");
    Ok(())
}

const L1: f64 = 0.08;
const L2: f64 = 0.15;

/// Foot position of the five-bar (coaxial motors, equal links) in closed form,
/// on the branch farther from the motors.
fn closed_form_foot(q1: f64, q2: f64) -> Vector2<f64> {
    let a = Vector2::new(q1.cos(), q1.sin()) * L1;
    let b = Vector2::new(q2.cos(), q2.sin()) * L1;
    let d = (b - a).norm();
    let u = (b - a) / d;
    let h = (L2 * L2 - d * d / 4.0).sqrt();
    let m = a + u * (d / 2.0);
    let perp = Vector2::new(-u.y, u.x);
    let (p1, p2) = (m + perp * h, m - perp * h);
    if p1.norm() >= p2.norm() { p1 } else { p2 }
}

/// Runs the demo and prints the table and a summary.
pub fn run(args: &Args) -> Result<()> {
    let model = Model::from_urdf_str(FIVEBAR_URDF, &LoadOptions::default())
        .context("bundled five-bar URDF")?
        .with_loop_closure(
            "distal_a",
            Vector3::new(L2, 0.0, 0.0),
            "distal_b",
            Vector3::new(L2, 0.0, 0.0),
            &["knee_a", "knee_b"],
        )?;
    let idx = |n: &str| model.q_index(n);
    let (ma, ka, mb, kb) = (
        idx("motor_a")?,
        idx("knee_a")?,
        idx("motor_b")?,
        idx("knee_b")?,
    );
    let foot = model.link_id("foot")?;
    let mut data = Data::new(&model);
    let dt = 1.0 / 500.0;
    let mut q = vec![0.0; model.nq()];
    q[ka] = -1.2;
    q[kb] = 1.2;
    println!(
        "velcontact demo: five-bar of Table I (l1 = l4 = 0.08 m, l2 = l3 = 0.15 m, l5 = 0), loop closed from motor encoders"
    );
    println!(
        "{:>7} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "t [s]", "q_a", "q_b", "foot x", "foot y", "|err| [m]", "|v| [m/s]", "w_z [1/s]"
    );
    let (mut max_pos, mut max_vel) = (0.0f64, 0.0f64);
    for k in 0..args.steps {
        let t = f64::from(k) * dt;
        // Fig. 5-like motion: the leg swings while it extends.
        let (qa, qb) = (
            0.9 + 0.3 * (2.0 * t).sin(),
            -0.9 + 0.3 * (2.0 * t).sin() - 0.2 * (3.0 * t).sin(),
        );
        let (wa, wb) = (
            0.6 * (2.0 * t).cos(),
            0.6 * (2.0 * t).cos() - 0.6 * (3.0 * t).cos(),
        );
        q[ma] = qa;
        q[mb] = qb;
        solve_loop_positions(&model, &mut data, &mut q, 1e-12, 50)
            .with_context(|| format!("loop closure at t = {t:.3} s"))?;
        let mut qd = vec![0.0; model.nv()];
        qd[ma] = wa;
        qd[mb] = wb;
        solve_loop_velocities(&model, &mut data, &q, &mut qd)?;
        let tw = link_twist(&model, &mut data, foot, &q, &qd, None, None)?;
        let pose = data.link_pose(&model, foot);
        let p = pose.translation.vector.xy();
        let expected = closed_form_foot(qa, qb);
        let err = (p - expected).norm();
        let h = 1e-6;
        let fd = (closed_form_foot(qa + h * wa, qb + h * wb)
            - closed_form_foot(qa - h * wa, qb - h * wb))
            / (2.0 * h);
        let v_world = (pose.rotation * tw.linear).xy();
        max_pos = max_pos.max(err);
        max_vel = max_vel.max((v_world - fd).norm());
        if k % args.every == 0 {
            println!(
                "{t:>7.3} {qa:>9.4} {qb:>9.4} {:>10.6} {:>10.6} {err:>10.2e} {:>10.5} {:>10.4}",
                p.x,
                p.y,
                v_world.norm(),
                tw.angular.z
            );
        }
    }
    println!(
        "max foot position error vs closed form: {max_pos:.2e} m; max foot velocity error vs differentiated closed form: {max_vel:.2e} m/s"
    );
    if max_pos > 1e-9 || max_vel > 1e-6 {
        bail!(
            "the kinematics disagree with the closed form (position {max_pos:.2e} m, velocity {max_vel:.2e} m/s)"
        );
    }
    println!("ok: kinematics agree with the closed form");
    localize_part(&model, &mut data, q)?;
    match &args.example_dir {
        Some(dir) => example_log(dir, &dir.join("arm.mcap").display().to_string())?,
        None => {
            // The bundled files, written out for the command's file inputs.
            let dir = tempfile::Builder::new()
                .prefix("velcontact-demo-")
                .tempdir()
                .context("a temporary folder for the bundled example")?;
            std::fs::write(dir.path().join("arm.urdf"), EXAMPLE_URDF)
                .and_then(|()| std::fs::write(dir.path().join("arm.mcap"), EXAMPLE_MCAP))
                .context("writing the bundled example to a temporary folder")?;
            example_log(dir.path(), "examples/arm/arm.mcap")?;
        }
    }
    Ok(())
}

/// The contact part: the distal link slides against a stationary point at
/// `c*` on its +y face; the motor velocities are chosen so that `c*` has zero
/// normal velocity (eq. 8), and velcontact recovers `c*` from the joint
/// states alone, through the twist of eq. 5 and the planar outline of the
/// link's URDF box.
fn localize_part(model: &Model, data: &mut Data, mut q: Vec<f64>) -> Result<()> {
    let link = model.link_id("distal_a")?;
    let (ma, mb) = (model.q_index("motor_a")?, model.q_index("motor_b")?);
    let c_star = Vector3::new(0.1, 0.005, 0.0);
    let n_star = Vector3::new(0.0, 1.0, 0.0);
    let surface = Surface::planar_from_link(model, link, Some(5e-4))?;
    let localizer = VelocityLocalizer::new(surface, LocalizerOptions::default())?;
    let mut tracker = ContactTracker::new(localizer, TrackerOptions::default());
    let twist_of = |data: &mut Data, q: &[f64], wa: f64, wb: f64| -> Result<(Twist, Vec<f64>)> {
        let mut qd = vec![0.0; model.nv()];
        qd[ma] = wa;
        qd[mb] = wb;
        solve_loop_velocities(model, data, q, &mut qd)?;
        Ok((link_twist(model, data, link, q, &qd, None, None)?, qd))
    };
    let dt = 1.0 / 500.0;
    let mut worst = 0.0f64;
    println!(
        "\ncontact on distal_a at c* = (0.100, 0.005) m in the link frame, from joint states alone:"
    );
    println!(
        "{:>7} {:>10} {:>10} {:>12} {:>12}",
        "t [s]", "est x", "est y", "|err| [m]", "flag"
    );
    for k in 0..200 {
        let in_contact = k >= 10;
        let (tw, qd) = if in_contact {
            // Motor velocities in the null space of c*'s normal velocity.
            let (t1, _) = twist_of(data, &q, 1.0, 0.0)?;
            let (t2, _) = twist_of(data, &q, 0.0, 1.0)?;
            let (f1, f2) = (
                t1.normal_velocity(&c_star, &n_star),
                t2.normal_velocity(&c_star, &n_star),
            );
            let s = 0.8 / (f1 * f1 + f2 * f2).sqrt();
            twist_of(data, &q, f2 * s, -f1 * s)?
        } else {
            // Approaching: the +y face moves into the obstacle (eq. 9).
            let (t1, _) = twist_of(data, &q, 1.0, 0.0)?;
            let dir = if t1.normal_velocity(&c_star, &n_star) > 0.0 {
                0.3
            } else {
                -0.3
            };
            twist_of(data, &q, dir, 0.0)?
        };
        let step = tracker.step(&tw, in_contact)?;
        if in_contact {
            let e = step.estimate.context("an estimate in contact")?;
            let err = (e - c_star).norm();
            worst = worst.max(err);
            if k % 40 == 10 {
                println!(
                    "{:>7.3} {:>10.6} {:>10.6} {:>12.2e} {:>12?}",
                    f64::from(k) * dt,
                    e.x,
                    e.y,
                    err,
                    step.flag
                );
            }
        }
        for (qi, v) in q.iter_mut().zip(&qd) {
            *qi += v * dt;
        }
        solve_loop_positions(model, data, &mut q, 1e-12, 50)?;
    }
    println!("max contact error over the contact: {worst:.2e} m");
    if worst > 1e-6 {
        bail!("the contact estimate is off by {worst:.2e} m");
    }
    println!("ok: contact localized");
    Ok(())
}
