//! The benchmarks' candidate curve, shared by the criterion filter bench and
//! `benches/index-compare` (which includes this file by path).

use nalgebra::Vector3;
use velcontact_core::filter::WorldCandidates;

/// A 200-point helix-like candidate polyline (m), as a zero set would give:
/// radius 2 cm, 6 rad around, 15 cm along z, points about 1 mm apart;
/// `phase` turns it about z (rad).
pub fn helix(phase: f64) -> WorldCandidates {
    let points: Vec<Vector3<f64>> = (0..200)
        .map(|k| {
            let s = k as f64 / 199.0;
            Vector3::new(
                0.02 * (6.0 * s + phase).cos(),
                0.02 * (6.0 * s + phase).sin(),
                0.15 * s - 0.075,
            )
        })
        .collect();
    let segments = (0..199).map(|k| [k as u32, k as u32 + 1]).collect();
    WorldCandidates { points, segments }
}
