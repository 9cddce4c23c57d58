//! Grouping candidates into connected clusters.

use nalgebra::Vector3;

use super::zero_set::ZeroSet;
use crate::geometry::Surface;

/// A connected group of candidates: a distinct point in the plane, a curve
/// in space.
#[derive(Clone, Debug, PartialEq)]
pub struct Cluster {
    /// Representative point (link frame, m): the member nearest to the
    /// members' (weighted) mean, so it lies on the surface.
    pub point: Vector3<f64>,
    /// The normal at the representative point.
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
    parent: Vec<u32>,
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
}

fn finish(
    points: &[Vector3<f64>],
    normals: &[Vector3<f64>],
    weights: &dyn Fn(usize) -> f64,
    lengths: &dyn Fn(usize) -> f64,
    s: &mut ClusterScratch,
    out: &mut Vec<Cluster>,
) {
    let n = points.len();
    s.label.clear();
    s.slot.clear();
    s.slot.resize(n, u32::MAX);
    s.sums.clear();
    for i in 0..n {
        let r = s.uf.find(i as u32) as usize;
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
    for i in 0..n {
        let k = s.label[i] as usize;
        let mean = s.sums[k].0 / s.sums[k].1;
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
    for seg in &zs.segments {
        s.uf.union(seg[0], seg[1]);
        let l = (zs.points[seg[1] as usize] - zs.points[seg[0] as usize]).norm() * 0.5;
        half_len[seg[0] as usize] += l;
        half_len[seg[1] as usize] += l;
    }
    // Join nearby points (pieces meeting at an edge): sweep along x.
    let mut order = std::mem::take(&mut s.order);
    order.clear();
    order.extend(0..n as u32);
    order.sort_unstable_by(|&a, &b| zs.points[a as usize].x.total_cmp(&zs.points[b as usize].x));
    for a in 0..order.len() {
        let pa = zs.points[order[a] as usize];
        for &ob in &order[a + 1..] {
            let pb = zs.points[ob as usize];
            if pb.x - pa.x > join {
                break;
            }
            if (pb - pa).norm() <= join {
                s.uf.union(order[a], ob);
            }
        }
    }
    s.order = order;
    let hl = &half_len;
    finish(
        &zs.points,
        &zs.normals,
        &|i| if hl[i] > 0.0 { hl[i] } else { 1.0 },
        &|i| hl[i],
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
    s.uf.reset(n);
    // slot[sample] = position in idx (u32::MAX when not a candidate).
    s.slot.clear();
    s.slot.resize(surface.len(), u32::MAX);
    for (k, &i) in idx.iter().enumerate() {
        s.slot[i as usize] = k as u32;
    }
    for (k, &i) in idx.iter().enumerate() {
        for &j in &list[offsets[i as usize] as usize..offsets[i as usize + 1] as usize] {
            let kj = s.slot[j as usize];
            if kj != u32::MAX {
                s.uf.union(k as u32, kj);
            }
        }
    }
    pts.clear();
    nrm.clear();
    pts.extend(idx.iter().map(|&i| surface.points()[i as usize]));
    nrm.extend(idx.iter().map(|&i| surface.normals()[i as usize]));
    let w = surface.weights();
    finish(
        pts,
        nrm,
        &|k| w[idx[k] as usize].max(1e-300),
        &|_| 0.0,
        s,
        out,
    );
}
