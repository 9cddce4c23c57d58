//! One step's candidate set in the world frame ([`WorldCandidates`]), its
//! check, and the stratified draws on it that place particles at a reset
//! and at recovery ([`Placer`]).

use nalgebra::Vector3;

use crate::rng::SplitMix64;
use crate::{Error, Result};

/// One step's candidate set in the world frame: points, optionally joined
/// by segments (index pairs) into polylines. The world-frame counterpart
/// of [`crate::localize::Candidates`], which is in the link frame.
#[derive(Clone, Debug, Default)]
pub struct WorldCandidates {
    /// Candidate points (world, m).
    pub points: Vec<Vector3<f64>>,
    /// Index pairs of points joined by the candidate curve.
    pub segments: Vec<[u32; 2]>,
}

/// The earlier name of [`WorldCandidates`], which differed from the link
/// frame's [`crate::localize::Candidates`] by one word.
#[deprecated(
    since = "0.1.0",
    note = "renamed WorldCandidates: the name says its frame"
)]
pub type CandidateSet = WorldCandidates;

impl WorldCandidates {
    /// Empties the set, keeping its buffers.
    pub fn clear(&mut self) {
        self.points.clear();
        self.segments.clear();
    }

    /// Checks that the points are finite and the segments index them.
    pub(crate) fn check(&self) -> Result<()> {
        crate::error::check_finite_points(
            "candidates_world",
            self.points.iter().map(|p| p.as_slice()),
        )?;
        let n = self.points.len() as u32;
        if let Some((i, s)) = self
            .segments
            .iter()
            .enumerate()
            .find(|(_, s)| s[0] >= n || s[1] >= n)
        {
            return Err(Error::invalid(
                format!("segments[{i}]"),
                format!("point indices below {n}"),
                format!("{s:?}"),
            ));
        }
        Ok(())
    }
}

/// Draws points on a candidate set evenly by arc length along its segments
/// (stratified: the `i`-th of `m` draws falls in the `i`-th of `m` equal
/// stretches), or on its points in turn when it has no segments.
pub(super) struct Placer<'a> {
    set: &'a WorldCandidates,
    cum: &'a [f64],
    total: f64,
}

impl<'a> Placer<'a> {
    /// A placer on `set`, with `cum` the buffer for its cumulative segment
    /// lengths.
    pub(super) fn new(set: &'a WorldCandidates, cum: &'a mut Vec<f64>) -> Self {
        cum.clear();
        let mut total = 0.0;
        for sg in &set.segments {
            total += (set.points[sg[1] as usize] - set.points[sg[0] as usize]).norm();
            cum.push(total);
        }
        Self { set, cum, total }
    }

    /// The `i`-th of `m` draws. Its segment is found by bisection when
    /// `seg` is `usize::MAX`, else by walking on from `seg` (a segment at
    /// or before it: draws in increasing `i` walk on from the last one's);
    /// `seg` is left at it.
    pub(super) fn place_from(
        &self,
        i: usize,
        m: usize,
        r: &mut SplitMix64,
        seg: &mut usize,
    ) -> Vector3<f64> {
        let (pts, segs) = (&self.set.points, &self.set.segments);
        if segs.is_empty() || self.total <= 0.0 {
            return pts[i % pts.len()];
        }
        let u = (i as f64 + r.uniform()) / m as f64 * self.total;
        // The first segment whose cumulative length reaches `u`, as a
        // bisection would find it.
        let k = if *seg == usize::MAX {
            self.cum.partition_point(|&c| c < u).min(segs.len() - 1)
        } else {
            let mut k = (*seg).min(segs.len() - 1);
            while k + 1 < segs.len() && self.cum[k] < u {
                k += 1;
            }
            k
        };
        *seg = k;
        let start = if k == 0 { 0.0 } else { self.cum[k - 1] };
        let len = self.cum[k] - start;
        let (a, b) = (pts[segs[k][0] as usize], pts[segs[k][1] as usize]);
        a + (b - a)
            * if len > 0.0 {
                ((u - start) / len).clamp(0.0, 1.0)
            } else {
                0.5
            }
    }
}
