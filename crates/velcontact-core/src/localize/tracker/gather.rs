//! The zero set's pieces grouped into hypotheses (faces, and edges with
//! the normals their motion can observe), and their likelihoods.

use nalgebra::Vector3;

use super::contact_tracker::ContactTracker;
use super::track::{EQ9_FLOOR, Hypo, PartSum, Track, ln_normal, normal_cdf};
use crate::geometry::{Piece, SampleKind};
use crate::spatial::Twist;

impl ContactTracker {
    /// The hypotheses of this step's candidates. With an exact zero set:
    /// its connected parts, each on one kind of piece, grouped here from the
    /// zero set itself (not from the localizer's clusters, whose joining
    /// radius is a fraction of the sample spacing): points joined by a
    /// segment, or at the same place on pieces of the same kind, belong
    /// together; a part lies either on faces of one normal (or one curved
    /// piece), or on one edge whose two normals the motion sees, which is a
    /// cone. Each part's hypothesis is its point nearest the part's mean.
    /// Without a zero set (sampled candidates): the clusters, with the kind
    /// of their nearest candidate sample.
    pub(super) fn gather(&mut self) {
        self.hypos.clear();
        let s = self.localizer.surface();
        let c = &self.candidates;
        let zs = &c.zero_set;
        if !zs.points.is_empty() {
            let n = zs.points.len();
            let sc = &mut self.group;
            sc.kind.clear();
            // Per point: (is_cone, class id, normal or first cone normal,
            // second cone normal).
            for i in 0..n {
                let piece = zs.pieces.get(i).and_then(|&p| s.pieces().get(p as usize));
                let (mut cone, mut normal) = (false, zs.normals[i]);
                let mut second = normal;
                let mut class = u32::MAX; // flat: grouped by normal
                match piece {
                    Some(Piece::Edge { normals, .. }) => {
                        match self.edge_seen[zs.pieces[i] as usize] {
                            [true, true] => {
                                cone = true;
                                normal = normals[0];
                                second = normals[1];
                                class = zs.pieces[i];
                            }
                            [true, false] => normal = normals[0],
                            [false, true] => normal = normals[1],
                            _ => {}
                        }
                        if !cone {
                            second = normal;
                        }
                    }
                    Some(Piece::Triangle { .. }) | Some(Piece::Segment { .. }) | None => {}
                    Some(_) => class = zs.pieces[i], // curved: one piece
                }
                sc.kind.push((cone, class, normal, second));
            }
            sc.uf.reset(n);
            let same = |a: &(bool, u32, Vector3<f64>, Vector3<f64>),
                        b: &(bool, u32, Vector3<f64>, Vector3<f64>)| {
                a.0 == b.0 && a.1 == b.1 && (a.1 != u32::MAX || a.2.dot(&b.2) > 1.0 - 1e-9)
            };
            for seg in &zs.segments {
                let (x, y) = (seg[0], seg[1]);
                if same(&sc.kind[x as usize], &sc.kind[y as usize]) {
                    sc.uf.union(x, y);
                }
            }
            // Points at the same place (shared by neighbouring pieces).
            let tol2 = (1e-9 * s.radius().max(1e-9)).powi(2);
            sc.order.clear();
            sc.order.extend(0..n as u32);
            sc.order
                .sort_by(|&a, &b| zs.points[a as usize].x.total_cmp(&zs.points[b as usize].x));
            for ia in 0..n {
                let a = sc.order[ia] as usize;
                for &b in &sc.order[ia + 1..] {
                    let b = b as usize;
                    if zs.points[b].x - zs.points[a].x > tol2.sqrt() {
                        break;
                    }
                    if (zs.points[a] - zs.points[b]).norm_squared() <= tol2
                        && same(&sc.kind[a], &sc.kind[b])
                    {
                        sc.uf.union(a as u32, b as u32);
                    }
                }
            }
            // Per part, its centroid as a curve (length-weighted segment
            // midpoints; the mean of its points if it has no segment), then
            // the part's point nearest that centroid. A part's points are
            // where the zero set crosses piece boundaries, so their plain
            // mean, or the point among them nearest it, would move with the
            // triangulation: a planar link's zero line across a box face
            // would be reported where it crosses the face's diagonal.
            sc.sums.clear();
            sc.slot.clear();
            sc.slot.resize(n, u32::MAX);
            for i in 0..n {
                let r = sc.uf.find(i as u32) as usize;
                if sc.slot[r] == u32::MAX {
                    sc.slot[r] = sc.sums.len() as u32;
                    sc.sums.push(PartSum {
                        points: Vector3::zeros(),
                        count: 0,
                        mids: Vector3::zeros(),
                        length: 0.0,
                        best: f64::INFINITY,
                        at: zs.points[i],
                        index: i as u32,
                    });
                }
                let e = &mut sc.sums[sc.slot[r] as usize];
                e.points += zs.points[i];
                e.count += 1;
            }
            for seg in &zs.segments {
                let (a, b) = (seg[0] as usize, seg[1] as usize);
                if sc.uf.find(a as u32) != sc.uf.find(b as u32) {
                    continue;
                }
                let e = &mut sc.sums[sc.slot[sc.uf.find(a as u32) as usize] as usize];
                let len = (zs.points[b] - zs.points[a]).norm();
                e.mids += (zs.points[a] + zs.points[b]) * (0.5 * len);
                e.length += len;
            }
            for e in sc.sums.iter_mut() {
                if e.length > 0.0 {
                    e.mids /= e.length;
                } else {
                    e.mids = e.points / e.count as f64;
                }
            }
            for i in 0..n {
                let r = sc.uf.find(i as u32) as usize;
                let e = &mut sc.sums[sc.slot[r] as usize];
                let d = (zs.points[i] - e.mids).norm_squared();
                if d < e.best {
                    e.best = d;
                    e.at = zs.points[i];
                    e.index = i as u32;
                }
            }
            for seg in &zs.segments {
                let (a, b) = (seg[0] as usize, seg[1] as usize);
                if sc.uf.find(a as u32) != sc.uf.find(b as u32) {
                    continue;
                }
                let e = &mut sc.sums[sc.slot[sc.uf.find(a as u32) as usize] as usize];
                let (pa, pb) = (zs.points[a], zs.points[b]);
                let ab = pb - pa;
                let l2 = ab.norm_squared();
                if l2 <= 0.0 {
                    continue;
                }
                let u = ((e.mids - pa).dot(&ab) / l2).clamp(0.0, 1.0);
                let p = pa + ab * u;
                let d = (p - e.mids).norm_squared();
                if d < e.best {
                    e.best = d;
                    e.at = p;
                    e.index = if u < 0.5 { a as u32 } else { b as u32 };
                }
            }
            for e in &sc.sums {
                let i = e.index as usize;
                let (cone, _, normal, second) = sc.kind[i];
                self.hypos.push(Hypo {
                    point: e.at,
                    normal: if cone { zs.normals[i] } else { normal },
                    cone: [normal, second],
                    is_cone: cone,
                });
            }
            return;
        }
        for cl in &c.clusters {
            let (mut cone, mut is_cone) = ([cl.normal; 2], false);
            if !c.indices.is_empty() {
                // Sampled candidates: the nearest candidate sample's kind.
                let (mut best, mut bi) = (f64::INFINITY, 0usize);
                for &i in &c.indices {
                    let d = (s.points()[i as usize] - cl.point).norm_squared();
                    if d < best {
                        best = d;
                        bi = i as usize;
                    }
                }
                if s.kinds()[bi] != SampleKind::Face {
                    let cn = s.cone_normals(bi);
                    if cn.len() >= 2 {
                        // The two normals farthest apart bound the cone.
                        let (mut lo, mut hi) = (cn[0], cn[1]);
                        let mut dmin = f64::INFINITY;
                        for a in cn {
                            for b in cn {
                                let d = a.dot(b);
                                if d < dmin {
                                    dmin = d;
                                    lo = *a;
                                    hi = *b;
                                }
                            }
                        }
                        cone = [lo, hi];
                        is_cone = true;
                    }
                }
            }
            self.hypos.push(Hypo {
                point: cl.point,
                normal: cl.normal,
                cone,
                is_cone,
            });
        }
    }

    /// The log-likelihood ratio of a track at `p` for twist `tw`: its
    /// predictive density of `c_n` (see the module docs), mixed with weight
    /// [`TrackerOptions::outlier`] with a null density, against that null.
    /// The null is uniform over the normal velocities the point could show
    /// at this step: `|u|` (its speed) for a cone, `g R` for a face (the
    /// spread of `c_n` over a face of the link's size), at least two noise
    /// standard deviations. A piece whose `c_n` stays within the noise
    /// whatever the motion (a face the link never moves along its normal)
    /// then scores about zero: it is no evidence.
    pub(super) fn llr(
        &self,
        tr: &Track,
        p: &Vector3<f64>,
        tw: &Twist,
        sigma: f64,
        slide: f64,
        dt: f64,
    ) -> f64 {
        let r = self.localizer.surface().radius();
        let u = tw.point_velocity(p);
        let (ln_model, rho) = if tr.is_cone {
            let (a, b) = (tr.cone[0].dot(&u), tr.cone[1].dot(&u));
            let (lo, hi) = (a.min(b), a.max(b));
            let mid = 0.5 * (lo + hi);
            let lm = if hi - lo < 1e-3 * sigma {
                ln_normal(mid, sigma)
            } else {
                let p0 = normal_cdf(hi / sigma) - normal_cdf(lo / sigma);
                (p0.max(1e-300) / (hi - lo)).ln()
            };
            (lm, u.norm().max(2.0 * sigma))
        } else {
            let y = tr.normal.dot(&u);
            let g = tr.normal.cross(&tw.angular).norm();
            // The track's own predicted spread, at least the slide.
            let pv = (tr.var + 2.0 * dt * tr.cov_pv + dt * dt * tr.var_v).max(slide * slide);
            let lm = ln_normal(y, (sigma * sigma + g * g * pv).sqrt());
            (lm, (g * r).max(2.0 * sigma))
        };
        let eps = self.options.outlier;
        let ln_null = -(2.0 * rho).ln();
        // ln((1 - eps) L + eps L_null) - ln L_null
        let a = (1.0 - eps).ln() + ln_model;
        let b = eps.ln() + ln_null;
        let m = a.max(b);
        m + ((a - m).exp() + (b - m).exp()).ln() - ln_null
    }

    /// The variance (m^2) of a hypothesis' position: on a face, the zero
    /// of `c_n` is where `c_n` crosses its noise, `sigma / g` from it (`g =
    /// |n x w|`, the rate of `c_n` along the face), at most the link's size;
    /// on an edge the zero sits on the edge, known to the noise of the
    /// motion over the link, `R sigma / v_max`.
    ///
    /// `sigma` here is the noise the data show (the RMS of the best face
    /// hypothesis' `c_n` in excess of its prediction's), at least
    /// [`TrackerOptions::noise_floor`], not the conservative model that
    /// weighs hypotheses against each other: the position follows the
    /// measured scatter, so noisy data give a filtered zero set, and exact
    /// data with a zero floor the exact one. The floor keeps a track from
    /// following the zero set where it runs off while the link barely
    /// turns: a soft contact's compression rate, or an encoder's
    /// quantization, over a small `g` moves it by centimetres.
    pub(super) fn meas_var(&self, h: &Hypo, tw: &Twist, r: f64) -> f64 {
        let vmax = self.speed(tw).max(1e-300);
        let sigma = self
            .resid
            .sqrt()
            .max(self.options.noise_floor)
            .max(1e-12 * vmax);
        let sd = if h.is_cone {
            r * sigma / vmax
        } else {
            let g = h.normal.cross(&tw.angular).norm();
            (sigma / g.max(1e-300)).min(r)
        };
        (sd * sd).max(1e-18)
    }

    /// Eq. 9's log-probability for a point born at `p` with cone `cone`.
    pub(super) fn eq9(&self, p: &Vector3<f64>, cone: &[Vector3<f64>; 2]) -> f64 {
        let Some(b) = self.before else {
            return 0.0;
        };
        let vb = self.speed(&b);
        let margin = self.localizer.approach_threshold(&b);
        let u = b.point_velocity(p);
        let y = cone[0].dot(&u).max(cone[1].dot(&u));
        // The approach must clear the margin: within a quarter of it (plus
        // the noise floor) the test is soft, beyond it sharp. The noise of
        // `c_n` in contact (compression, slip) does not apply to the free
        // motion before the impact.
        let pr = normal_cdf((y - margin) / (0.25 * margin + self.options.noise_floor));
        // Among the points that pass, the one struck is likelier the faster
        // it approached: surface points sweep into a still obstacle at a
        // rate proportional to their normal speed, so the prior odds of
        // being hit first go as `c_n(t0-)` (relative to the largest point
        // speed, at least the margin).
        let flux = (y.max(margin).max(1e-300) / vb.max(1e-300)).min(1.0);
        (EQ9_FLOOR + (1.0 - EQ9_FLOOR) * pr).ln() + flux.ln()
    }
}
