//! `velcontact demo`: the bundled five-bar example.

use anyhow::{Context, Result, bail};
use nalgebra::{Vector2, Vector3};
use velcontact_core::kinematics::{Data, link_twist, solve_loop_positions, solve_loop_velocities};
use velcontact_core::model::{LoadOptions, Model};

/// The paper's five-bar (Table I), bundled in the binary.
pub const FIVEBAR_URDF: &str = include_str!("../../../../examples/fivebar/fivebar.urdf");

/// Arguments of `velcontact demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Number of steps of the motor trajectory (at 500 Hz).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u32).range(2..=1_000_000))]
    steps: u32,
    /// Print every N-th step of the table.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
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
    Ok(())
}
