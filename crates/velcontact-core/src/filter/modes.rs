//! Separate modes of the particle cloud (several contacts on one link), by
//! mean shift under a flat kernel.

use nalgebra::Vector3;

use super::filter::ParticleFilter;

impl ParticleFilter {
    /// Separate modes of the particle cloud (several contacts on one link):
    /// the peaks of its weight density under a flat kernel of `radius` (m),
    /// found by mean shift, each particle joining the nearest peak within
    /// `radius`. Returns `(centre, weight)` for modes above `min_weight`,
    /// heaviest first; the centre is the weighted mean of its particles.
    ///
    /// Particles are tried as seeds by weight (ties by index), skipping any
    /// within `radius` of an earlier seed or of a found peak; each seed
    /// climbs to a peak (`c <- ` the weighted mean of the particles within
    /// `radius` of `c`, until it moves less than `radius / 100`, at most
    /// 50 times), which is new unless within `radius` of a found one.
    /// Climbing makes the modes independent of the particles' order: a
    /// cluster is found whole from a seed on its edge, where taking the
    /// seed as the centre would split it. Each climbing step looks only at
    /// the particles within `radius` of `c` along the axis of the cloud's
    /// largest extent (sorted along it once).
    ///
    /// A `radius` that is not a positive length gives no modes.
    pub fn modes(&self, radius: f64, min_weight: f64) -> Vec<(Vector3<f64>, f64)> {
        if !(radius > 0.0 && radius.is_finite()) {
            return Vec::new();
        }
        let (xs, ws) = (&self.state.particles, &self.state.weights);
        let r2 = radius * radius;
        // Sorts by an order-preserving integer key of an `f64`, then index.
        let sorted = |key: &dyn Fn(usize) -> f64| {
            let mut v: Vec<(u64, u32)> = (0..xs.len())
                .map(|i| {
                    let b = key(i).to_bits();
                    let k = if b >> 63 == 1 { !b } else { b | 1 << 63 };
                    (k, i as u32)
                })
                .collect();
            v.sort_unstable();
            v
        };
        let order = sorted(&|i| -ws[i]);
        let (lo, hi) = xs.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), x| (lo.inf(x), hi.sup(x)),
        );
        let ax = (hi - lo).imax();
        let band: Vec<(f64, u32)> = sorted(&|i| xs[i][ax])
            .into_iter()
            .map(|(_, i)| (xs[i as usize][ax], i))
            .collect();
        // Calls `f(i)` for the particles within `radius` of `c`.
        let within = |c: &Vector3<f64>, f: &mut dyn FnMut(usize)| {
            let from = band.partition_point(|b| b.0 < c[ax] - radius);
            for &(v, i) in &band[from..] {
                if v > c[ax] + radius {
                    break;
                }
                if (xs[i as usize] - c).norm_squared() <= r2 {
                    f(i as usize);
                }
            }
        };
        // Particles within `radius` of a seed or a peak: no more seeds.
        let mut covered = vec![false; xs.len()];
        let mut peaks: Vec<Vector3<f64>> = Vec::new();
        for i in order.into_iter().map(|(_, i)| i as usize) {
            if ws[i] <= 0.0 || covered[i] {
                continue;
            }
            let mut c = xs[i];
            within(&c, &mut |j| covered[j] = true);
            for _ in 0..50 {
                let (mut s, mut w) = (Vector3::zeros(), 0.0);
                within(&c, &mut |j| {
                    s += xs[j] * ws[j];
                    w += ws[j];
                });
                if w <= 0.0 {
                    break;
                }
                let next = s / w;
                let step2 = (next - c).norm_squared();
                c = next;
                if step2 <= 1e-4 * r2 {
                    break;
                }
            }
            if !peaks.iter().any(|p| (p - c).norm_squared() <= r2) {
                within(&c, &mut |j| covered[j] = true);
                peaks.push(c);
            }
        }
        // Each particle to its nearest peak within `radius`.
        let mut nearest = vec![(f64::INFINITY, usize::MAX); xs.len()];
        for (k, p) in peaks.iter().enumerate() {
            within(p, &mut |j| {
                let d2 = (xs[j] - p).norm_squared();
                if d2 < nearest[j].0 {
                    nearest[j] = (d2, k);
                }
            });
        }
        let mut sums = vec![(Vector3::zeros(), 0.0); peaks.len()];
        for ((x, &w), &(_, k)) in xs.iter().zip(ws).zip(&nearest) {
            if k != usize::MAX {
                sums[k].0 += x * w;
                sums[k].1 += w;
            }
        }
        let mut out: Vec<(Vector3<f64>, f64)> = sums
            .into_iter()
            .filter(|m| m.1 > 0.0 && m.1 >= min_weight)
            .map(|m| (m.0 / m.1, m.1))
            .collect();
        out.sort_by(|a, b| b.1.total_cmp(&a.1));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::FilterOptions;
    use crate::rng::SplitMix64;

    #[test]
    fn modes_do_not_depend_on_the_particles_order() {
        // Two clusters with equal weights (as after resampling), 600
        // particles of 1.5 mm spread about `a` and 400 about `b`, 40 mm
        // away. Taking the first particle met as a mode's centre splits a
        // cluster when that particle is on its edge; here it is 4 mm out.
        let (a, b) = (
            Vector3::new(0.01, 0.02, 0.03),
            Vector3::new(0.05, 0.02, 0.03),
        );
        let mut r = SplitMix64::new(3);
        let mut xs: Vec<Vector3<f64>> = (0..1000)
            .map(|i| (if i < 600 { a } else { b }) + Vector3::from(r.normal3()) * 1.5e-3)
            .collect();
        xs[0] = a + Vector3::new(4e-3, 0.0, 0.0);
        let mut f = ParticleFilter::new(FilterOptions {
            num_particles: 1000,
            ..Default::default()
        })
        .unwrap();
        for order in 0..4 {
            if order > 0 {
                // A shuffle (Fisher-Yates), the edge particle kept first.
                for i in (2..xs.len()).rev() {
                    let j = 1 + (r.next_u64() % i as u64) as usize;
                    xs.swap(i, j);
                }
            }
            f.state.particles.copy_from_slice(&xs);
            let m = f.modes(5e-3, 0.01);
            assert_eq!(m.len(), 2, "order {order}: {m:?}");
            assert!((m[0].0 - a).norm() < 3e-4, "order {order}: {m:?}");
            assert!((m[1].0 - b).norm() < 3e-4, "order {order}: {m:?}");
            assert!((m[0].1 - 0.6).abs() < 0.01, "order {order}: {m:?}");
        }
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(f.modes(bad, 0.0).is_empty(), "radius {bad}");
        }
    }
}
