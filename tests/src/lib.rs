//! Shared helpers of velcontact's cross-crate integration tests (the tests
//! themselves are in `tests/`).

use std::path::PathBuf;

use nalgebra::{Isometry3, Vector3};
use velcontact_core::model::{LoadOptions, Model};
use velcontact_core::spatial::{Twist, se3_log};

/// Path of a fixture file in `tests/fixtures/`.
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

/// A small deterministic generator (SplitMix64) for seeded test inputs.
pub struct Rng(pub u64);

impl Rng {
    /// Next value uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// A vector of `n` values uniform in `[lo, hi)`.
    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }

    /// A random pose with translation in `[-1, 1)^3` and any rotation.
    pub fn pose(&mut self) -> Isometry3<f64> {
        let t = Vector3::new(
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
        );
        let w = Vector3::new(
            self.uniform(-2.0, 2.0),
            self.uniform(-2.0, 2.0),
            self.uniform(-2.0, 2.0),
        );
        Isometry3::new(t, w)
    }

    /// A random twist with parts in `[-s, s)`.
    pub fn twist(&mut self, s: f64) -> Twist {
        let v = self.vec(6, -s, s);
        Twist::from_slice(&v)
    }
}

/// Body twist by central differences of a pose trajectory:
/// `log(H(-h)^-1 H(+h)) / (2h)`, second-order accurate.
pub fn body_twist_fd(minus: &Isometry3<f64>, plus: &Isometry3<f64>, h: f64) -> Twist {
    se3_log(&minus.inv_mul(plus)) * (0.5 / h)
}

/// Spatial (world) twist by central differences: `log(H(+h) H(-h)^-1) / (2h)`.
pub fn spatial_twist_fd(minus: &Isometry3<f64>, plus: &Isometry3<f64>, h: f64) -> Twist {
    se3_log(&(plus * minus.inverse())) * (0.5 / h)
}

/// The five-bar fixture with its loop closed at the distal tips and the
/// knees passive (the paper's Table I mechanism).
pub fn fivebar_closed() -> Model {
    Model::from_urdf_file(fixture("fivebar.urdf"), &LoadOptions::default())
        .expect("fixture loads")
        .with_loop_closure(
            "distal_a",
            Vector3::new(0.15, 0.0, 0.0),
            "distal_b",
            Vector3::new(0.15, 0.0, 0.0),
            &["knee_a", "knee_b"],
        )
        .expect("valid closure")
}

/// A seven-joint arm of boxes (joints `j1`..`j7` alternating about z and
/// y, links `l1`..`l7` of 2.0 down to 0.8 kg), the estimator tests' robot.
pub fn box_arm7() -> Model {
    let mut xml = String::from(r#"<robot name="arm7"><link name="base"/>"#);
    let axes = [
        "0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1",
    ];
    let mut parent = "base".to_string();
    for (i, ax) in axes.iter().enumerate() {
        let name = format!("l{}", i + 1);
        xml += &format!(
            r#"<link name="{name}">
              <inertial><origin xyz="0 0 0.07"/><mass value="{m}"/>
                <inertia ixx="0.01" iyy="0.01" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial>
              <collision><origin xyz="0 0 0.07"/><geometry><box size="0.06 0.05 0.14"/></geometry></collision>
            </link>
            <joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="{name}"/>
              <origin xyz="0 0 {z}"/><axis xyz="{ax}"/><limit lower="-3" upper="3" effort="100" velocity="3"/></joint>"#,
            m = 2.0 - 0.2 * i as f64,
            k = i + 1,
            z = if i == 0 { 0.1 } else { 0.15 },
        );
        parent = name;
    }
    xml += "</robot>";
    Model::from_urdf_str(&xml, &LoadOptions::default()).unwrap()
}
