//! A uniform grid over a step's candidate segments, rebuilt each step in
//! reused buffers (no allocation once grown), for capped nearest-distance
//! queries: the exact distance to the nearest segment when it is within the
//! cap, the cap otherwise.

use nalgebra::Vector3;

use super::particle::CandidateSet;

/// Most cells the grid may have; coarser cells beyond.
const MAX_CELLS: usize = 1 << 18;

/// Segments (or points, as zero-length segments) bucketed by grid cell.
#[derive(Clone, Debug, Default)]
pub(crate) struct SegmentGrid {
    origin: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    fill: Vec<u32>,
    a: Vec<Vector3<f64>>,
    b: Vec<Vector3<f64>>,
}

#[inline]
fn seg_d2(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).norm_squared()
}

impl SegmentGrid {
    /// Rebuilds over `set` with cells of at least `cell` (m).
    pub fn rebuild(&mut self, set: &CandidateSet, cell: f64) {
        self.a.clear();
        self.b.clear();
        if set.segments.is_empty() {
            self.a.extend_from_slice(&set.points);
            self.b.extend_from_slice(&set.points);
        } else {
            for s in &set.segments {
                self.a.push(set.points[s[0] as usize]);
                self.b.push(set.points[s[1] as usize]);
            }
            // Points in no segment still count.
            self.fill.clear();
            self.fill.resize(set.points.len(), 0);
            for s in &set.segments {
                self.fill[s[0] as usize] = 1;
                self.fill[s[1] as usize] = 1;
            }
            for (p, used) in set.points.iter().zip(&self.fill) {
                if *used == 0 {
                    self.a.push(*p);
                    self.b.push(*p);
                }
            }
        }
        if self.a.is_empty() {
            self.dims = [0; 3];
            return;
        }
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for (a, b) in self.a.iter().zip(&self.b) {
            lo = lo.inf(a).inf(b);
            hi = hi.sup(a).sup(b);
        }
        let mut c = cell.max(1e-9);
        let ext = hi - lo;
        loop {
            let d = ext.map(|e| (e / c).floor() as usize + 1);
            if d.x * d.y * d.z <= MAX_CELLS {
                self.dims = [d.x, d.y, d.z];
                break;
            }
            c *= 2.0;
        }
        self.cell = c;
        self.origin = lo;
        let ncell = self.dims[0] * self.dims[1] * self.dims[2];
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        // Count, prefix-sum, fill (a segment goes in every cell its box meets).
        for pass in 0..2 {
            if pass == 1 {
                let mut acc = 0;
                for s in self.start.iter_mut() {
                    let n = *s;
                    *s = acc;
                    acc += n;
                }
                self.items.clear();
                self.items.resize(acc as usize, 0);
                self.fill.clear();
                self.fill.extend_from_slice(&self.start[..ncell]);
            }
            for k in 0..self.a.len() {
                let (ca, cb) = (self.cell_of(&self.a[k]), self.cell_of(&self.b[k]));
                for x in ca[0].min(cb[0])..=ca[0].max(cb[0]) {
                    for y in ca[1].min(cb[1])..=ca[1].max(cb[1]) {
                        for z in ca[2].min(cb[2])..=ca[2].max(cb[2]) {
                            let i = self.index(x, y, z);
                            if pass == 0 {
                                self.start[i] += 1;
                            } else {
                                self.items[self.fill[i] as usize] = k as u32;
                                self.fill[i] += 1;
                            }
                        }
                    }
                }
            }
        }
    }

    #[inline]
    fn cell_of(&self, p: &Vector3<f64>) -> [usize; 3] {
        let f = |k: usize| {
            (((p[k] - self.origin[k]) / self.cell).floor().max(0.0) as usize).min(self.dims[k] - 1)
        };
        [f(0), f(1), f(2)]
    }

    #[inline]
    fn index(&self, x: usize, y: usize, z: usize) -> usize {
        (x * self.dims[1] + y) * self.dims[2] + z
    }

    /// `min(d^2, cap2)` with `d` the distance from `p` to the nearest
    /// segment; `cap2` must not exceed `cell^2` (one ring of cells is read).
    #[inline]
    pub fn capped_d2(&self, p: &Vector3<f64>, cap2: f64) -> f64 {
        if self.a.is_empty() {
            return cap2;
        }
        // Cell coordinates shifted by one so that truncation is a floor.
        let mut cell = [0usize; 3];
        let mut frac = [0.0f64; 3];
        for k in 0..3 {
            let u = (p[k] - self.origin[k]) / self.cell + 1.0;
            if !(u >= 0.0 && u < self.dims[k] as f64 + 2.0) {
                return cap2;
            }
            let c = u as usize;
            cell[k] = c;
            frac[k] = (u - c as f64) * self.cell;
        }
        let mut best = cap2;
        let in_grid = |k: usize, c: usize| c >= 1 && c <= self.dims[k];
        if (0..3).all(|k| in_grid(k, cell[k])) {
            best = self.scan_cell(p, cell[0] - 1, cell[1] - 1, cell[2] - 1, best);
        }
        // Neighbours only on the sides nearer than the best distance so far.
        let reach = best.sqrt();
        let range = |k: usize| -> (usize, usize) {
            let lo = if frac[k] < reach {
                cell[k].saturating_sub(1)
            } else {
                cell[k]
            };
            let hi = if self.cell - frac[k] < reach {
                cell[k] + 1
            } else {
                cell[k]
            };
            (lo, hi)
        };
        let (rx, ry, rz) = (range(0), range(1), range(2));
        for x in rx.0..=rx.1 {
            if !in_grid(0, x) {
                continue;
            }
            for y in ry.0..=ry.1 {
                if !in_grid(1, y) {
                    continue;
                }
                for z in rz.0..=rz.1 {
                    if !in_grid(2, z) || [x, y, z] == cell {
                        continue;
                    }
                    best = self.scan_cell(p, x - 1, y - 1, z - 1, best);
                }
            }
        }
        best
    }

    #[inline]
    fn scan_cell(&self, p: &Vector3<f64>, x: usize, y: usize, z: usize, mut best: f64) -> f64 {
        let i = self.index(x, y, z);
        for &k in &self.items[self.start[i] as usize..self.start[i + 1] as usize] {
            best = best.min(seg_d2(p, &self.a[k as usize], &self.b[k as usize]));
        }
        best
    }

    /// Exact squared distance to the nearest segment by brute force (tests).
    #[cfg(test)]
    pub fn brute_d2(&self, p: &Vector3<f64>) -> f64 {
        self.a
            .iter()
            .zip(&self.b)
            .map(|(a, b)| seg_d2(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn capped_distance_matches_brute_force() {
        let mut rng = SplitMix64::new(5);
        let mut u = || rng.uniform();
        let points: Vec<Vector3<f64>> = (0..300)
            .map(|k| {
                Vector3::new(
                    (k as f64 * 0.05).cos() * 0.05,
                    (k as f64 * 0.05).sin() * 0.05,
                    k as f64 * 1e-4,
                )
            })
            .collect();
        let segments: Vec<[u32; 2]> = (0..299)
            .filter(|k| k % 17 != 0)
            .map(|k| [k, k + 1])
            .collect();
        let set = CandidateSet { points, segments };
        let mut g = SegmentGrid::default();
        let cap = 0.008;
        g.rebuild(&set, cap);
        for _ in 0..2000 {
            let p = Vector3::new(u() * 0.14 - 0.07, u() * 0.14 - 0.07, u() * 0.05 - 0.01);
            let exact = g.brute_d2(&p).min(cap * cap);
            assert_eq!(g.capped_d2(&p, cap * cap), exact);
        }
    }
}
