//! A static 3-d tree rebuilt each step in reused buffers (no allocation once
//! grown), for nearest-candidate queries.

use nalgebra::Vector3;

/// An implicit balanced k-d tree over points: the median of each index range
/// is its node, split on the axis of largest extent.
#[derive(Clone, Debug, Default)]
pub struct KdTree {
    points: Vec<Vector3<f64>>,
    idx: Vec<u32>,
    axis: Vec<u8>,
}

impl KdTree {
    /// Rebuilds over `points` (copied into the tree's buffer).
    pub fn rebuild(&mut self, points: impl Iterator<Item = Vector3<f64>>) {
        self.points.clear();
        self.points.extend(points);
        self.idx.clear();
        self.idx.extend(0..self.points.len() as u32);
        self.axis.clear();
        self.axis.resize(self.points.len(), 0);
        let n = self.idx.len();
        self.build(0, n);
    }

    fn build(&mut self, lo: usize, hi: usize) {
        if hi - lo <= 1 {
            return;
        }
        let (mut mn, mut mx) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for &i in &self.idx[lo..hi] {
            mn = mn.inf(&self.points[i as usize]);
            mx = mx.sup(&self.points[i as usize]);
        }
        let ext = mx - mn;
        let ax = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = (lo + hi) / 2;
        let pts = &self.points;
        self.idx[lo..hi].select_nth_unstable_by(mid - lo, |&a, &b| {
            pts[a as usize][ax].total_cmp(&pts[b as usize][ax])
        });
        self.axis[mid] = ax as u8;
        self.build(lo, mid);
        self.build(mid + 1, hi);
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree is empty.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The point with index `i` (as given to `rebuild`).
    pub fn point(&self, i: usize) -> Vector3<f64> {
        self.points[i]
    }

    /// The nearest point to `q`: `(index, squared distance)`; `None` when empty.
    pub fn nearest(&self, q: &Vector3<f64>) -> Option<(usize, f64)> {
        if self.idx.is_empty() {
            return None;
        }
        let mut best = (usize::MAX, f64::INFINITY);
        self.search(0, self.idx.len(), q, &mut best);
        Some(best)
    }

    fn search(&self, lo: usize, hi: usize, q: &Vector3<f64>, best: &mut (usize, f64)) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let i = self.idx[mid] as usize;
        let p = &self.points[i];
        let d2 = (p - q).norm_squared();
        if d2 < best.1 {
            *best = (i, d2);
        }
        if hi - lo == 1 {
            return;
        }
        let ax = self.axis[mid] as usize;
        let diff = q[ax] - p[ax];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(near.0, near.1, q, best);
        if diff * diff < best.1 {
            self.search(far.0, far.1, q, best);
        }
    }

    /// Calls `f(index)` for every point within `r` of `q`.
    pub fn within(&self, q: &Vector3<f64>, r: f64, f: &mut impl FnMut(usize)) {
        self.within_rec(0, self.idx.len(), q, r * r, r, f);
    }

    fn within_rec(
        &self,
        lo: usize,
        hi: usize,
        q: &Vector3<f64>,
        r2: f64,
        r: f64,
        f: &mut impl FnMut(usize),
    ) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let i = self.idx[mid] as usize;
        let p = &self.points[i];
        if (p - q).norm_squared() <= r2 {
            f(i);
        }
        if hi - lo == 1 {
            return;
        }
        let ax = self.axis[mid] as usize;
        let diff = q[ax] - p[ax];
        if diff <= r {
            self.within_rec(lo, mid, q, r2, r, f);
        }
        if diff >= -r {
            self.within_rec(mid + 1, hi, q, r2, r, f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn nearest_and_within_match_brute_force() {
        let mut rng = SplitMix64::new(3);
        let mut v = || Vector3::new(rng.uniform(), rng.uniform(), rng.uniform() * 0.1);
        let pts: Vec<Vector3<f64>> = (0..500).map(|_| v()).collect();
        let mut t = KdTree::default();
        t.rebuild(pts.iter().copied());
        for _ in 0..200 {
            let q = v();
            let (i, d2) = t.nearest(&q).unwrap();
            let bf = pts
                .iter()
                .map(|p| (p - q).norm_squared())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(d2, bf);
            assert_eq!((pts[i] - q).norm_squared(), bf);
            let mut got = Vec::new();
            t.within(&q, 0.1, &mut |k| got.push(k));
            got.sort_unstable();
            let want: Vec<usize> = (0..pts.len())
                .filter(|&k| (pts[k] - q).norm() <= 0.1)
                .collect();
            assert_eq!(got, want);
        }
    }
}
