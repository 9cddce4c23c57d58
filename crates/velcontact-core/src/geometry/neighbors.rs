//! Neighbour lists of a surface's samples, for clustering candidates.

use std::collections::HashMap;

use nalgebra::Vector3;

use super::surface::Surface;

impl Surface {
    /// Neighbour lists (CSR: offsets, indices): samples within `1.75 *
    /// spacing`, computed once on first use.
    pub(crate) fn neighbors(&self) -> &(Vec<u32>, Vec<u32>) {
        self.neighbors.get_or_init(|| {
            let r = 1.75 * self.spacing;
            let cell = |c: &Vector3<f64>| {
                [
                    (c.x / r).floor() as i64,
                    (c.y / r).floor() as i64,
                    (c.z / r).floor() as i64,
                ]
            };
            let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
            for (i, c) in self.points.iter().enumerate() {
                grid.entry(cell(c)).or_default().push(i as u32);
            }
            let mut offsets = Vec::with_capacity(self.len() + 1);
            let mut list = Vec::new();
            offsets.push(0u32);
            for c in &self.points {
                let k = cell(c);
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(v) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                                for &j in v {
                                    if (self.points[j as usize] - c).norm() <= r {
                                        list.push(j);
                                    }
                                }
                            }
                        }
                    }
                }
                offsets.push(list.len() as u32);
            }
            (offsets, list)
        })
    }
}
