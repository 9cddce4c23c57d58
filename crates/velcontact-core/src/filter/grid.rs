//! A uniform grid over a step's candidate segments, rebuilt each step in
//! reused buffers (no allocation once grown), for capped nearest-distance
//! queries: the exact distance to the nearest segment when it is within the
//! cap, the cap otherwise.

use nalgebra::Vector3;

use super::candidates::WorldCandidates;

/// Most cells the grid may have; coarser cells beyond.
const MAX_CELLS: usize = 1 << 18;

/// Segments (or points, as zero-length segments) bucketed by grid cell.
#[derive(Clone, Debug, Default)]
pub(crate) struct SegmentGrid {
    /// Where the cells are (origin, cells per axis).
    layout: GridLayout,
    cell: f64,
    /// Cells between a cell and the farthest that can hold a segment within
    /// the cap of it.
    reach: usize,
    start: Vec<u32>,
    items: Vec<u32>,
    fill: Vec<u32>,
    a: Vec<Vector3<f64>>,
    b: Vec<Vector3<f64>>,
    /// Per segment: start, direction `b - a` and `1 / |b - a|^2` (0 for a
    /// point), so a query is a few multiply-adds.
    segs: Vec<Seg>,
    /// The segments again, in cell order (`items` order), each as
    /// `[a, d, 1 / |d|^2, 0]` in one cache line, so a cell's scan reads
    /// contiguous memory.
    cell_segs: Vec<[f64; 8]>,
    /// Per segment, the cells of its two ends.
    ends: Vec<[[usize; 3]; 2]>,
}

/// Where a [`SegmentGrid`]'s cells are, without its segments: enough for
/// [`GridLayout::key`], so particles can find their cells while the
/// segments are bucketed.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct GridLayout {
    origin: Vector3<f64>,
    /// `1 / cell` (1/m).
    inv: f64,
    /// Cells per axis, all 0 for an empty grid.
    dims: [usize; 3],
}

impl GridLayout {
    /// Number of cells (keys are below it).
    pub fn num_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// The cell of `p` as a key, or `u32::MAX` outside the grid (no segment
    /// within a cell's size of it), and always for an empty grid.
    #[inline]
    pub fn key(&self, p: &Vector3<f64>) -> u32 {
        let mut i = [0usize; 3];
        for k in 0..3 {
            let u = (p[k] - self.origin[k]) * self.inv;
            // Also false for NaN.
            if !(u >= 0.0 && u < self.dims[k] as f64) {
                return u32::MAX;
            }
            // Through `u32`: `u` is below the grid's size, and a float to
            // 64-bit unsigned conversion is a long sequence on x86-64.
            i[k] = u as u32 as usize;
        }
        self.index(i[0], i[1], i[2]) as u32
    }

    /// The index of cell `(x, y, z)`, `z` fastest.
    #[inline]
    fn index(&self, x: usize, y: usize, z: usize) -> usize {
        (x * self.dims[1] + y) * self.dims[2] + z
    }
}

/// `x.floor()` as an integer, without the libm call that `f64::floor`
/// becomes on baseline x86-64 (no SSE4.1); `x` is finite and small here.
#[inline(always)]
fn floor(x: f64) -> i64 {
    let i = x as i64;
    i - ((i as f64) > x) as i64
}

/// Most segments gathered around a cell for [`SegmentGrid::cell_list`].
const ID_CAP: usize = 512;
/// Most segments a [`CellList`] holds.
pub(crate) const LIST_CAP: usize = 96;

/// The segments that can be nearest to the points of one cell, each as
/// `[a - c, d, 1 / |d|^2, d(c, s)]` (start relative to the cell's centre
/// `c`, direction `b - a`, inverse squared length, 0 for a point, and
/// distance from `c`) in single precision, sorted by `d(c, s)`. Relative
/// to the centre, coordinates are within a few cells, so single precision
/// leaves errors of nanometres, against measurement noise of millimetres.
#[derive(Clone, Debug)]
pub(crate) struct CellList {
    seg: [[f32; 8]; LIST_CAP],
    len: usize,
    centre: [f64; 3],
    /// Scratch of [`SegmentGrid::cell_list`]: the segments gathered, with
    /// their squared distances from the centre, the sort keys of those
    /// kept, and per segment the call that last gathered it (`stamp`
    /// counts the calls).
    ids: [u32; ID_CAP],
    dc: [(f64, u32); ID_CAP],
    keys: [u64; LIST_CAP],
    seen: Vec<u32>,
    stamp: u32,
}

impl Default for CellList {
    fn default() -> Self {
        Self {
            seg: [[0.0; 8]; LIST_CAP],
            len: 0,
            centre: [0.0; 3],
            ids: [0; ID_CAP],
            dc: [(0.0, 0); ID_CAP],
            keys: [0; LIST_CAP],
            seen: Vec::new(),
            stamp: 0,
        }
    }
}

/// Particles measured together by [`CellList::capped_d2_lanes`]: eight
/// single-precision lanes fill a 256-bit register.
pub(crate) const LANES: usize = 8;

/// The relative slack of [`CellList::capped_d2_lanes`]'s stopping test,
/// far above the single-precision rounding of its few operations.
const SLACK: f32 = 1e-5;

impl CellList {
    /// The cell's centre (world, m): the lanes are relative to it.
    #[cfg(test)]
    fn centre(&self) -> &[f64; 3] {
        &self.centre
    }

    /// `min(d^2, cap2)` over the list's segments for a point `p` of the
    /// list's cell (tests; the filter measures eight at a time).
    #[cfg(test)]
    pub fn capped_d2(&self, p: &Vector3<f64>, cap2: f64) -> f64 {
        self.capped_d2_points([p; LANES], cap2)[0]
    }

    /// `min(d^2, cap2)` over the list's segments for eight points `p` of
    /// the list's cell (world, m): [`CellList::capped_d2_lanes`] on them
    /// relative to the cell's centre, in single precision, with the cap
    /// given back exactly (so `d^2 < cap2` says within the cap).
    #[inline(always)]
    pub fn capped_d2_points(&self, p: [&Vector3<f64>; LANES], cap2: f64) -> [f64; LANES] {
        let c = &self.centre;
        let mut q = [[0.0f32; LANES]; 3];
        for (l, p) in p.iter().enumerate() {
            for k in 0..3 {
                q[k][l] = (p[k] - c[k]) as f32;
            }
        }
        let cap2_32 = cap2 as f32;
        self.capped_d2_lanes(&q, cap2_32)
            .map(|d| if d >= cap2_32 { cap2 } else { d as f64 })
    }

    /// The squared distance of [`CellList::capped_d2_lanes`] from lane
    /// point `q` to segment `g`, in the same arithmetic.
    #[inline(always)]
    fn lane_d2(g: &[f32; 8], q: [f32; 3]) -> f32 {
        let (wx, wy, wz) = (q[0] - g[0], q[1] - g[1], q[2] - g[2]);
        let t = ((wx * g[3] + wy * g[4] + wz * g[5]) * g[6]).clamp(0.0, 1.0);
        let (ex, ey, ez) = (wx - g[3] * t, wy - g[4] * t, wz - g[5] * t);
        ex * ex + ey * ey + ez * ez
    }

    /// `min(d^2, cap2)` over the list's segments for eight points of the
    /// list's cell, relative to its centre `c` (`q[axis][lane]`), in single
    /// precision: the minimum over every segment, but the scan stops once
    /// no later segment can matter. A point `p` of the cell has
    /// `d(p, s) >= d(c, s) - |p - c|`, and the list is sorted by
    /// `d(c, s)`; so once `d(c, s) - |p - c|`, less a relative slack of
    /// [`SLACK`], is positive and its square exceeds the lane's best, no
    /// later segment can be nearer to that lane, nor within the cap. The
    /// scan ends when that holds for all eight lanes (tested every second
    /// segment).
    #[inline(always)]
    fn capped_d2_lanes(&self, q: &[[f32; LANES]; 3], cap2: f32) -> [f32; LANES] {
        let mut delta = [0.0f32; LANES];
        for l in 0..LANES {
            delta[l] = (q[0][l] * q[0][l] + q[1][l] * q[1][l] + q[2][l] * q[2][l]).sqrt();
        }
        let mut best = [cap2; LANES];
        for (j, g) in self.seg[..self.len].iter().enumerate() {
            if j % 2 == 0 {
                let dc = g[7];
                let mut done = true;
                for l in 0..LANES {
                    let lb = (dc - delta[l]) - SLACK * (dc + delta[l]);
                    done &= (lb > 0.0) & (lb * lb > best[l]);
                }
                if done {
                    break;
                }
            }
            for l in 0..LANES {
                let d2 = Self::lane_d2(g, [q[0][l], q[1][l], q[2][l]]);
                // A select, not `f32::min`, whose NaN rule costs two more
                // instructions: squared distances are never NaN (nor -0).
                best[l] = if d2 < best[l] { d2 } else { best[l] };
            }
        }
        best
    }

    /// [`CellList::capped_d2_lanes`] without the early stop (tests).
    #[cfg(test)]
    fn capped_d2_all(&self, q: [f32; 3], cap2: f32) -> f32 {
        self.seg[..self.len]
            .iter()
            .map(|g| Self::lane_d2(g, q))
            .fold(cap2, |b, d| if d < b { d } else { b })
    }
}

/// The smallest squared distance from `p` to `segs`, or `best` (two lanes).
#[inline(always)]
fn min_d2(segs: &[[f64; 8]], p: &[f64; 3], best: f64) -> f64 {
    let d2 = |g: &[f64; 8]| {
        let (wx, wy, wz) = (p[0] - g[0], p[1] - g[1], p[2] - g[2]);
        let t = ((wx * g[3] + wy * g[4] + wz * g[5]) * g[6]).clamp(0.0, 1.0);
        let (ex, ey, ez) = (wx - g[3] * t, wy - g[4] * t, wz - g[5] * t);
        ex * ex + ey * ey + ez * ez
    };
    let mut pairs = segs.chunks_exact(2);
    let (mut b0, mut b1) = (best, best);
    for pr in &mut pairs {
        b0 = b0.min(d2(&pr[0]));
        b1 = b1.min(d2(&pr[1]));
    }
    for g in pairs.remainder() {
        b0 = b0.min(d2(g));
    }
    b0.min(b1)
}

#[derive(Clone, Copy, Debug, Default)]
struct Seg {
    a: [f64; 3],
    d: [f64; 3],
    inv_l2: f64,
}

#[cfg(test)]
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

impl Seg {
    fn d2(&self, p: &[f64; 3]) -> f64 {
        let w = [p[0] - self.a[0], p[1] - self.a[1], p[2] - self.a[2]];
        let t = ((w[0] * self.d[0] + w[1] * self.d[1] + w[2] * self.d[2]) * self.inv_l2)
            .clamp(0.0, 1.0);
        let e = [
            w[0] - self.d[0] * t,
            w[1] - self.d[1] * t,
            w[2] - self.d[2] * t,
        ];
        e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
    }
}

impl SegmentGrid {
    /// Rebuilds over `set` with cells of at least `cell` (m), for queries
    /// within `cap` (m): [`SegmentGrid::layout`], then
    /// [`SegmentGrid::bucket`].
    #[cfg(test)]
    pub fn rebuild(&mut self, set: &WorldCandidates, cell: f64, cap: f64) {
        self.layout(set, cell, cap);
        self.bucket();
    }

    /// The first part of a rebuild over `set`: the segments' ends and the
    /// cells. Returns where the cells are; the grid answers no query
    /// until [`SegmentGrid::bucket`] has bucketed the segments.
    pub fn layout(&mut self, set: &WorldCandidates, cell: f64, cap: f64) -> GridLayout {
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
            self.layout = GridLayout::default();
            return self.layout;
        }
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for (a, b) in self.a.iter().zip(&self.b) {
            lo = lo.inf(a).inf(b);
            hi = hi.sup(a).sup(b);
        }
        // A margin of cells as wide as the cap on every side: every point
        // within the cap of a segment is in the grid, and the segments
        // within the cap of a cell are in the `reach` cells around it.
        let mut c = cell.max(1e-9);
        let ext = hi - lo;
        let dims;
        loop {
            let reach = ((cap / c) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
            let d = ext.map(|e| (e / c).floor() as usize + 1 + 2 * reach);
            if d.x * d.y * d.z <= MAX_CELLS {
                dims = [d.x, d.y, d.z];
                self.reach = reach;
                break;
            }
            c *= 2.0;
        }
        self.cell = c;
        self.layout = GridLayout {
            origin: lo - Vector3::repeat(c * self.reach as f64),
            inv: 1.0 / c,
            dims,
        };
        self.layout
    }

    /// The second part of a rebuild: each segment into the cells its box
    /// meets, after [`SegmentGrid::layout`].
    pub fn bucket(&mut self) {
        self.segs.clear();
        if self.a.is_empty() {
            return;
        }
        self.segs.extend(self.a.iter().zip(&self.b).map(|(a, b)| {
            let d = b - a;
            let l2 = d.norm_squared();
            Seg {
                a: [a.x, a.y, a.z],
                d: [d.x, d.y, d.z],
                inv_l2: if l2 > 0.0 { 1.0 / l2 } else { 0.0 },
            }
        }));
        let ncell = self.layout.num_cells();
        self.ends.clear();
        for (a, b) in self.a.iter().zip(&self.b) {
            let e = [self.cell_of(a), self.cell_of(b)];
            self.ends.push(e);
        }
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
                let (ca, cb) = (self.ends[k][0], self.ends[k][1]);
                for x in ca[0].min(cb[0])..=ca[0].max(cb[0]) {
                    for y in ca[1].min(cb[1])..=ca[1].max(cb[1]) {
                        for z in ca[2].min(cb[2])..=ca[2].max(cb[2]) {
                            let i = self.layout.index(x, y, z);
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
        self.cell_segs.clear();
        self.cell_segs.extend(self.items.iter().map(|&k| {
            let sg = &self.segs[k as usize];
            [
                sg.a[0], sg.a[1], sg.a[2], sg.d[0], sg.d[1], sg.d[2], sg.inv_l2, 0.0,
            ]
        }));
    }

    #[inline]
    fn cell_of(&self, p: &Vector3<f64>) -> [usize; 3] {
        // The integer floor: `f64::floor` is a libm call on baseline x86-64.
        let f = |k: usize| {
            (floor((p[k] - self.layout.origin[k]) / self.cell).max(0) as usize)
                .min(self.layout.dims[k] - 1)
        };
        [f(0), f(1), f(2)]
    }

    /// The cell of `p` as a key ([`GridLayout::key`]).
    #[cfg(test)]
    pub fn key(&self, p: &Vector3<f64>) -> u32 {
        self.layout.key(p)
    }

    /// The segments that can be nearest, within `cap2`, to some point of
    /// cell `key` (all in the cells within `reach` of it, the cap given to
    /// [`SegmentGrid::rebuild`] being at least `sqrt(cap2)`). With `c` the cell's centre and `r` its
    /// half-diagonal, every point `p` of the cell has
    /// `|d(p, s) - d(c, s)| <= r`, so a segment with
    /// `d(c, s) - r > min(min_s' d(c, s') + r, cap)` is never nearest nor
    /// within the cap. Returns `false` when the list would overflow.
    pub fn cell_list(&self, key: u32, cap2: f64, out: &mut CellList) -> bool {
        out.len = 0;
        let nz = self.layout.dims[2];
        let ny = self.layout.dims[1];
        let k = key as usize;
        let (x, y, z) = (k / (ny * nz), (k / nz) % ny, k % nz);
        // Each segment once: `seen` holds, per segment, the call that last
        // took it.
        if out.seen.len() < self.segs.len() {
            out.seen.resize(self.segs.len(), 0);
        }
        out.stamp = out.stamp.wrapping_add(1);
        if out.stamp == 0 {
            out.seen.iter_mut().for_each(|v| *v = 0);
            out.stamp = 1;
        }
        let (ids, seen, stamp) = (&mut out.ids, &mut out.seen, out.stamp);
        let mut n = 0;
        let e = self.reach;
        for xi in x.saturating_sub(e)..=(x + e).min(self.layout.dims[0] - 1) {
            for yi in y.saturating_sub(e)..=(y + e).min(ny - 1) {
                let row = (xi * ny + yi) * nz;
                for zi in z.saturating_sub(e)..=(z + e).min(nz - 1) {
                    let i = row + zi;
                    let (s, e) = (self.start[i] as usize, self.start[i + 1] as usize);
                    for &id in &self.items[s..e] {
                        if seen[id as usize] != stamp {
                            seen[id as usize] = stamp;
                            if n == ID_CAP {
                                return false;
                            }
                            ids[n] = id;
                            n += 1;
                        }
                    }
                }
            }
        }
        let ids = &ids[..n];
        let h = 0.5 * self.cell;
        let c = [
            self.layout.origin[0] + (x as f64 + 0.5) * self.cell,
            self.layout.origin[1] + (y as f64 + 0.5) * self.cell,
            self.layout.origin[2] + (z as f64 + 0.5) * self.cell,
        ];
        let r = h * 3f64.sqrt();
        // Squared distances from the centre, unique segments only; the
        // distances only for those that may be kept (a square root is the
        // dearest operation here). `sqrt` is monotonic, so the nearest
        // segment's distance plus `r` is the least of all `d + r`.
        let dc = &mut out.dc;
        let mut m = 0;
        let mut near2 = f64::INFINITY;
        for &id in ids {
            let d2 = self.segs[id as usize].d2(&c);
            dc[m] = (d2, id);
            near2 = near2.min(d2);
            m += 1;
        }
        let upper = near2.sqrt() + r;
        // (With a little slack for rounding.) Those kept, sorted by
        // distance from the centre in single precision (as stored), ties
        // by index: the same list for the same cell whatever the order the
        // segments were gathered in. The bits of a non-negative `f32`
        // order as its values, so the sort key is one integer.
        let bound = (upper.min(cap2.sqrt()) + r) * (1.0 + 1e-9);
        // Beyond this, `sqrt(d2) > bound` whatever the roundings.
        let bound2 = bound * bound * (1.0 + 1e-12);
        let mut len = 0;
        for &(d2, id) in &dc[..m] {
            if d2 > bound2 {
                continue;
            }
            let d = d2.sqrt();
            if d <= bound {
                if len == LIST_CAP {
                    return false;
                }
                out.keys[len] = ((d as f32).to_bits() as u64) << 32 | id as u64;
                len += 1;
            }
        }
        let keys = &mut out.keys[..len];
        keys.sort_unstable();
        out.centre = c;
        out.len = len;
        for (o, &k) in out.seg.iter_mut().zip(keys.iter()) {
            let (d, id) = (f32::from_bits((k >> 32) as u32), k as u32);
            let g = &self.segs[id as usize];
            // The inverse squared length in single precision: 0 (a point)
            // where it would overflow.
            let inv = g.inv_l2 as f32;
            *o = [
                (g.a[0] - c[0]) as f32,
                (g.a[1] - c[1]) as f32,
                (g.a[2] - c[2]) as f32,
                g.d[0] as f32,
                g.d[1] as f32,
                g.d[2] as f32,
                if inv.is_finite() { inv } else { 0.0 },
                d,
            ];
        }
        true
    }

    /// `min(d^2, cap2)` with `d` the distance from `p` to the nearest
    /// segment. Cells may be smaller than the cap: the query reads the
    /// point's own cell first, then every cell that the ball of the best
    /// distance so far reaches.
    #[inline]
    pub fn capped_d2(&self, p: &Vector3<f64>, cap2: f64) -> f64 {
        if self.segs.is_empty() {
            return cap2;
        }
        let pa = [p.x, p.y, p.z];
        let inv = 1.0 / self.cell;
        let mut u = [0.0f64; 3];
        for k in 0..3 {
            u[k] = (pa[k] - self.layout.origin[k]) * inv;
        }
        let cap = cap2.sqrt() * inv;
        // Entirely outside the grid's box grown by the cap: nothing within it.
        for k in 0..3 {
            if !(u[k] > -cap && u[k] < self.layout.dims[k] as f64 + cap) {
                return cap2;
            }
        }
        let own = [floor(u[0]), floor(u[1]), floor(u[2])];
        let inside = (0..3).all(|k| own[k] >= 0 && (own[k] as usize) < self.layout.dims[k]);
        let mut best = cap2;
        let own_i = if inside {
            let i = self
                .layout
                .index(own[0] as usize, own[1] as usize, own[2] as usize);
            best = self.scan(i, &pa, best);
            i
        } else {
            usize::MAX
        };
        let reach = best.sqrt() * inv;
        let range = |k: usize| -> (usize, usize) {
            let lo = floor(u[k] - reach).max(0) as usize;
            let hi = (floor(u[k] + reach).max(0) as usize).min(self.layout.dims[k] - 1);
            (lo, hi)
        };
        // The squared gap (in cells) from the point to a cell's slab along
        // an axis: a cell is read only when its box is nearer than `best`.
        let gap2 = |k: usize, c: usize| -> f64 {
            let g = (c as f64 - u[k]).max(u[k] - (c + 1) as f64).max(0.0);
            g * g
        };
        let (rx, ry, rz) = (range(0), range(1), range(2));
        let cell2 = self.cell * self.cell;
        for x in rx.0..=rx.1 {
            let gx = gap2(0, x);
            for y in ry.0..=ry.1 {
                let gxy = gx + gap2(1, y);
                if gxy * cell2 >= best {
                    continue;
                }
                let row = (x * self.layout.dims[1] + y) * self.layout.dims[2];
                for z in rz.0..=rz.1 {
                    let i = row + z;
                    if i != own_i
                        && self.start[i] != self.start[i + 1]
                        && (gxy + gap2(2, z)) * cell2 < best
                    {
                        best = self.scan(i, &pa, best);
                    }
                }
            }
        }
        best
    }

    /// The nearest squared distance among cell `i`'s segments, or `best`.
    /// Four independent lanes, so the arithmetic vectorizes.
    #[inline(always)]
    fn scan(&self, i: usize, p: &[f64; 3], best: f64) -> f64 {
        let (s, e) = (self.start[i] as usize, self.start[i + 1] as usize);
        min_d2(&self.cell_segs[s..e], p, best)
    }

    /// Exact squared distance to the nearest segment by brute force (tests),
    /// with the same arithmetic as the query.
    #[cfg(test)]
    pub fn brute_d2(&self, p: &Vector3<f64>) -> f64 {
        let pa = [p.x, p.y, p.z];
        let d = self
            .segs
            .iter()
            .map(|s| s.d2(&pa))
            .fold(f64::INFINITY, f64::min);
        // And it is the textbook distance.
        let textbook = self
            .a
            .iter()
            .zip(&self.b)
            .map(|(a, b)| seg_d2(p, a, b))
            .fold(f64::INFINITY, f64::min);
        assert!((d - textbook).abs() <= 1e-12 * textbook.max(1e-12));
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    #[test]
    fn cell_lists_match_brute_force() {
        let mut rng = SplitMix64::new(7);
        let mut u = || rng.uniform();
        let points: Vec<Vector3<f64>> = (0..300)
            .map(|k| {
                let s = k as f64 / 299.0;
                Vector3::new(
                    0.02 * (6.0 * s).cos(),
                    0.02 * (6.0 * s).sin(),
                    0.15 * s - 0.075,
                )
            })
            .chain((0..20).map(|k| Vector3::new(0.03, -0.01 * k as f64, 0.01)))
            .collect();
        let mut segments: Vec<[u32; 2]> = (0..299)
            .filter(|k| k % 37 != 0)
            .map(|k| [k, k + 1])
            .collect();
        // A long segment, and isolated points (the last ten).
        segments.push([300, 305]);
        let set = WorldCandidates { points, segments };
        for (cap, div) in [
            (0.002, 1.0),
            (0.008, 1.0),
            (0.008, 2.0),
            (0.008, 3.0),
            (0.03, 2.0),
        ] {
            let mut g = SegmentGrid::default();
            g.rebuild(&set, cap / div, cap);
            let mut list = CellList::default();
            let (mut inside, mut listed) = (0, 0);
            for _ in 0..5000 {
                let p = Vector3::new(u() * 0.1 - 0.05, u() * 0.1 - 0.05, u() * 0.2 - 0.1);
                let exact = g.brute_d2(&p).min(cap * cap);
                let key = g.key(&p);
                if key == u32::MAX {
                    assert_eq!(exact, cap * cap, "outside the grid but within the cap");
                    continue;
                }
                inside += 1;
                let got = if g.cell_list(key, cap * cap, &mut list) {
                    listed += 1;
                    // Sorted by distance from the centre.
                    assert!(list.seg[..list.len].windows(2).all(|w| w[0][7] <= w[1][7]));
                    // Eight lanes: `p` and seven other points of its cell,
                    // relative to its centre.
                    let lo = g.cell_of(&p).map(|i| i as f64);
                    let c = *list.centre();
                    let mut lanes = [0, 1, 2].map(|k| [(p[k] - c[k]) as f32; LANES]);
                    for l in 1..LANES {
                        let q =
                            Vector3::from_fn(|k, _| g.layout.origin[k] + (lo[k] + u()) * g.cell);
                        assert_eq!(g.key(&q), key);
                        for k in 0..3 {
                            lanes[k][l] = (q[k] - c[k]) as f32;
                        }
                    }
                    let cap2 = (cap * cap) as f32;
                    let eight = list.capped_d2_lanes(&lanes, cap2);
                    for (l, &got) in eight.iter().enumerate() {
                        let q = [lanes[0][l], lanes[1][l], lanes[2][l]];
                        // Stopping early changes nothing, to the bit...
                        assert_eq!(got, list.capped_d2_all(q, cap2), "lane {l} at {q:?}");
                        // ... and single precision next to nothing.
                        let w = Vector3::from_fn(|k, _| c[k] + q[k] as f64);
                        let exact = g.brute_d2(&w).min(cap * cap);
                        let got = if got >= cap2 { cap * cap } else { got as f64 };
                        assert!(
                            (got - exact).abs() <= 1e-5 * exact + 1e-14,
                            "lane {l} at {w:?}: {got} vs {exact}"
                        );
                    }
                    let d0 = list.capped_d2(&p, cap * cap);
                    assert_eq!(
                        d0,
                        if eight[0] >= cap2 {
                            cap * cap
                        } else {
                            eight[0] as f64
                        }
                    );
                    d0
                } else {
                    g.capped_d2(&p, cap * cap)
                };
                assert!(
                    (got - exact).abs() <= 1e-5 * exact + 1e-14,
                    "cap {cap} cell cap / {div} at {p:?}: {got} vs {exact}"
                );
            }
            assert!(inside > 500 && listed > inside / 2, "{inside} {listed}");
        }
    }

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
        let set = WorldCandidates { points, segments };
        let cap = 0.008;
        // Cells as large as the cap, and smaller than it.
        for cell in [cap, cap / 2.0, cap / 3.0] {
            let mut g = SegmentGrid::default();
            g.rebuild(&set, cell, cap);
            for _ in 0..2000 {
                let p = Vector3::new(u() * 0.16 - 0.08, u() * 0.16 - 0.08, u() * 0.07 - 0.02);
                let exact = g.brute_d2(&p).min(cap * cap);
                assert_eq!(g.capped_d2(&p, cap * cap), exact, "cell {cell}");
            }
        }
    }
}
