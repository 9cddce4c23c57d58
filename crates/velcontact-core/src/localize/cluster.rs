//! Grouping candidates into connected clusters.

use nalgebra::Vector3;

use super::zero_set::ZeroSet;
use crate::geometry::Surface;

/// A connected group of candidates: a distinct point in the plane, a curve
/// in space.
#[derive(Clone, Debug, PartialEq)]
pub struct Cluster {
    /// Representative point (link frame, m), on the candidates nearest to
    /// their (weighted) mean, so it lies on the surface: for samples the
    /// member nearest to it; for a zero set the point of the cluster's
    /// polyline nearest to it (independent of how finely it is sampled).
    pub point: Vector3<f64>,
    /// The normal at the representative point (on a zero-set segment, the
    /// normalized interpolation of its ends' normals).
    pub normal: Vector3<f64>,
    /// RMS distance of the members from their mean (m).
    pub spread: f64,
    /// Number of members.
    pub size: usize,
    /// Total length of the cluster's zero-set segments (m; 0 for points and
    /// sample clusters).
    pub length: f64,
}

/// Union-find with path halving, reusing its buffer.
#[derive(Clone, Debug, Default)]
pub(crate) struct UnionFind {
    pub parent: Vec<u32>,
}

impl UnionFind {
    pub fn reset(&mut self, n: usize) {
        self.parent.clear();
        self.parent.extend(0..n as u32);
    }
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = p;
            x = p;
        }
        x
    }
    pub fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb) as usize] = ra.min(rb);
        }
    }
}

/// Scratch for clustering.
#[derive(Clone, Debug, Default)]
pub(crate) struct ClusterScratch {
    pub uf: UnionFind,
    pub label: Vec<u32>,
    pub slot: Vec<u32>,
    pub sums: Vec<(Vector3<f64>, f64, usize, f64)>,
    pub best: Vec<(f64, u32)>,
    pub spread: Vec<f64>,
    pub half: Vec<f64>,
    pub order: Vec<u32>,
    /// Loose ends with their coordinate along the sweep.
    pub keyed: Vec<(f64, u32)>,
    /// Per surface sample: its position among the candidates, `u32::MAX`
    /// when not one; left all `u32::MAX` between calls, so a call resets
    /// only the entries it set instead of the whole surface.
    pub sample_slot: Vec<u32>,
}

fn finish(
    points: &[Vector3<f64>],
    normals: &[Vector3<f64>],
    segments: &[[u32; 2]],
    weights: impl Fn(usize) -> f64,
    lengths: impl Fn(usize) -> f64,
    s: &mut ClusterScratch,
    out: &mut Vec<Cluster>,
) {
    let n = points.len();
    s.label.clear();
    s.slot.clear();
    s.slot.resize(n, u32::MAX);
    s.sums.clear();
    // Every parent precedes its child (a union hangs the larger root under
    // the smaller), so one pass in order leaves each point's root.
    let parent = &mut s.uf.parent;
    for i in 0..n {
        parent[i] = parent[parent[i] as usize];
    }
    for i in 0..n {
        let r = s.uf.parent[i] as usize;
        if s.slot[r] == u32::MAX {
            s.slot[r] = s.sums.len() as u32;
            s.sums.push((Vector3::zeros(), 0.0, 0, 0.0));
        }
        let k = s.slot[r];
        s.label.push(k);
        let w = weights(i);
        let e = &mut s.sums[k as usize];
        e.0 += points[i] * w;
        e.1 += w;
        e.2 += 1;
        e.3 += lengths(i);
    }
    s.best.clear();
    s.best.resize(s.sums.len(), (f64::INFINITY, 0));
    s.spread.clear();
    s.spread.resize(s.sums.len(), 0.0);
    // The weighted sums become means, once per cluster.
    for e in s.sums.iter_mut() {
        e.0 /= e.1;
    }
    for i in 0..n {
        let k = s.label[i] as usize;
        let mean = s.sums[k].0;
        let d2 = (points[i] - mean).norm_squared();
        s.spread[k] += d2;
        if d2 < s.best[k].0 {
            s.best[k] = (d2, i as u32);
        }
    }
    out.clear();
    for (k, e) in s.sums.iter().enumerate() {
        let i = s.best[k].1 as usize;
        out.push(Cluster {
            point: points[i],
            normal: normals[i],
            spread: (s.spread[k] / e.2 as f64).sqrt(),
            size: e.2,
            length: e.3,
        });
    }
    // On a polyline, the nearest point may lie inside a segment.
    for seg in segments {
        let (a, b) = (seg[0] as usize, seg[1] as usize);
        let k = s.label[a] as usize;
        let (pa, d) = (points[a], points[b] - points[a]);
        let dd = d.norm_squared();
        if dd <= 0.0 {
            continue;
        }
        let u = ((s.sums[k].0 - pa).dot(&d) / dd).clamp(0.0, 1.0);
        if u <= 0.0 || u >= 1.0 {
            continue;
        }
        let p = pa + d * u;
        let d2 = (p - s.sums[k].0).norm_squared();
        if d2 < s.best[k].0 {
            s.best[k].0 = d2;
            let n = normals[a] * (1.0 - u) + normals[b] * u;
            out[k].point = p;
            out[k].normal = n.try_normalize(1e-300).unwrap_or(normals[a]);
        }
    }
}

/// Clusters the zero set: points joined by segments, and points closer than
/// `join` (m), are connected. Members are weighted by their segment length
/// (isolated points by one).
pub(crate) fn cluster_zero_set(
    zs: &ZeroSet,
    join: f64,
    s: &mut ClusterScratch,
    out: &mut Vec<Cluster>,
) {
    let n = zs.points.len();
    s.uf.reset(n);
    let mut half_len = std::mem::take(&mut s.half);
    half_len.clear();
    half_len.resize(n, 0.0);
    let mut degree = std::mem::take(&mut s.slot);
    degree.clear();
    degree.resize(n, 0);
    for seg in &zs.segments {
        s.uf.union(seg[0], seg[1]);
        let l = (zs.points[seg[1] as usize] - zs.points[seg[0] as usize]).norm() * 0.5;
        for &e in seg {
            half_len[e as usize] += l;
            degree[e as usize] += 1;
        }
    }
    // Join nearby points: pieces meeting at an edge, and isolated points.
    // A point inside a polyline is joined already, and pieces meet at their
    // ends, so loose ends (points on one segment) are joined to the loose
    // ends near them, and isolated points (on none) to any point near
    // them. Only the loose ends, a few per curve, are swept: a sweep over
    // all points goes quadratic when a curve runs at a constant coordinate
    // (a loop around a box).
    // The loose ends, each with its coordinate along the sweep (set below).
    let mut keyed = std::mem::take(&mut s.keyed);
    keyed.clear();
    keyed.extend(
        (0..n as u32)
            .filter(|&i| degree[i as usize] <= 1)
            .map(|i| (0.0, i)),
    );
    let join2 = join * join;
    let near =
        |a: u32, b: u32| (zs.points[a as usize] - zs.points[b as usize]).norm_squared() <= join2;
    // The sweep runs along the axis over which the loose ends spread most:
    // along a constant coordinate every pair would be within `join` in it
    // (the pieces across a bar's faces end on a ring around it).
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for &(_, i) in &keyed {
        lo = lo.inf(&zs.points[i as usize]);
        hi = hi.sup(&zs.points[i as usize]);
    }
    let axis = (hi - lo).imax();
    // Loose ends sorted along the axis (by their coordinate, so that the
    // sort compares numbers, not points), each compared with those within
    // `join` of it along it: a few dozen per step, and no pair is missed (a
    // pair within `join` is within it along any axis).
    for e in keyed.iter_mut() {
        e.0 = zs.points[e.1 as usize][axis];
    }
    keyed.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    for (k, &(xa, a)) in keyed.iter().enumerate() {
        if degree[a as usize] == 0 {
            for b in 0..n as u32 {
                if b != a && near(a, b) {
                    s.uf.union(a, b);
                }
            }
        }
        for &(xb, b) in &keyed[k + 1..] {
            if xb - xa > join {
                break;
            }
            if near(a, b) {
                s.uf.union(a, b);
            }
        }
    }
    s.keyed = keyed;
    s.slot = degree;
    let hl = &half_len;
    finish(
        &zs.points,
        &zs.normals,
        &zs.segments,
        |i| if hl[i] > 0.0 { hl[i] } else { 1.0 },
        |i| hl[i],
        s,
        out,
    );
    s.half = half_len;
}

/// Clusters sample candidates `idx` of `surface` through its neighbour graph.
pub(crate) fn cluster_samples(
    surface: &Surface,
    idx: &[u32],
    s: &mut ClusterScratch,
    out: &mut Vec<Cluster>,
    pts: &mut Vec<Vector3<f64>>,
    nrm: &mut Vec<Vector3<f64>>,
) {
    let (offsets, list) = surface.neighbors();
    let n = idx.len();
    let slot = &mut s.sample_slot;
    if slot.len() != surface.len() {
        slot.clear();
        slot.resize(surface.len(), u32::MAX);
    }
    for (k, &i) in idx.iter().enumerate() {
        slot[i as usize] = k as u32;
    }
    // Components by depth-first search over the neighbour graph, each
    // candidate's list read once; every member's parent is set to the
    // component's first (smallest) candidate, as union-find would leave
    // it, so `finish` finds the roots in one step.
    let parent = &mut s.uf.parent;
    parent.clear();
    parent.resize(n, u32::MAX);
    let stack = &mut s.order;
    for k0 in 0..n as u32 {
        if parent[k0 as usize] != u32::MAX {
            continue;
        }
        parent[k0 as usize] = k0;
        stack.clear();
        stack.push(k0);
        while let Some(k) = stack.pop() {
            let i = idx[k as usize] as usize;
            for &j in &list[offsets[i] as usize..offsets[i + 1] as usize] {
                let kj = slot[j as usize];
                if kj != u32::MAX && parent[kj as usize] == u32::MAX {
                    parent[kj as usize] = k0;
                    stack.push(kj);
                }
            }
        }
    }
    for &i in idx {
        slot[i as usize] = u32::MAX;
    }
    pts.clear();
    nrm.clear();
    pts.extend(idx.iter().map(|&i| surface.points()[i as usize]));
    nrm.extend(idx.iter().map(|&i| surface.normals()[i as usize]));
    let w = surface.weights();
    finish(
        pts,
        nrm,
        &[],
        |k| w[idx[k] as usize].max(1e-300),
        |_| 0.0,
        s,
        out,
    );
}
