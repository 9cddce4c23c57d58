//! The normal cones of a surface's edge and corner samples: each cone's
//! rows `a = [n; c x n]`, one per face normal that meets there, stored as
//! rows, as columns for the vectorized scans, as each cone's first two rows
//! side by side (an edge's whole cone), and as block bounds.

use nalgebra::{Vector3, Vector6};

use super::bounds::Block;

/// The cones of the edge and corner samples; cone `j` is sample
/// `num_faces + j` of its surface.
#[derive(Clone, Debug, Default)]
pub(crate) struct ConeTable {
    /// Cone `j`'s rows are `rows[start[j]..start[j + 1]]`.
    pub(crate) start: Vec<u32>,
    pub(crate) rows: Vec<Vector6<f64>>,
    /// `rows` one array per component, for a vectorized scan.
    pub(crate) cols: [Vec<f64>; 6],
    /// Bounds of the rows of each 64 cones.
    pub(crate) blocks: Vec<Block>,
    /// Per cone, its first two rows one array per component (first row:
    /// columns 0-5; second: 6-11; a one-row cone repeats it): an edge's
    /// whole cone, for the vectorized cone test.
    pub(crate) pair: [Vec<f64>; 12],
    /// The cones with more than two rows (corners), ascending: their further
    /// rows are tested one by one.
    pub(crate) more: Vec<u32>,
    /// The normal of each row.
    pub(crate) normals: Vec<Vector3<f64>>,
}

impl ConeTable {
    /// An empty table.
    pub(crate) fn new() -> Self {
        Self {
            start: vec![0],
            ..Self::default()
        }
    }

    /// Copies `rows` into `cols` and `pair`, lists the cones of more than
    /// two rows (`more`), and bounds the rows of each 64 cones (`blocks`),
    /// for the `ne` cones of `start`.
    pub(crate) fn build_columns(&mut self, ne: usize) {
        for (k, col) in self.cols.iter_mut().enumerate() {
            col.clear();
            col.extend(self.rows.iter().map(|a| a[k]));
        }
        for col in self.pair.iter_mut() {
            col.clear();
        }
        self.more.clear();
        for j in 0..ne {
            let (a0, a1) = (self.start[j] as usize, self.start[j + 1] as usize);
            let second = if a1 > a0 + 1 { a0 + 1 } else { a0 };
            for k in 0..6 {
                self.pair[k].push(self.rows[a0][k]);
                self.pair[6 + k].push(self.rows[second][k]);
            }
            if a1 > a0 + 2 {
                self.more.push(j as u32);
            }
        }
        self.blocks.clear();
        for j0 in (0..ne).step_by(64) {
            let j1 = (j0 + 64).min(ne);
            let mut b = Block {
                lo: [f64::INFINITY; 6],
                hi: [f64::NEG_INFINITY; 6],
            };
            let (a0, a1) = (self.start[j0] as usize, self.start[j1] as usize);
            for a in &self.rows[a0..a1] {
                for k in 0..6 {
                    b.lo[k] = b.lo[k].min(a[k]);
                    b.hi[k] = b.hi[k].max(a[k]);
                }
            }
            self.blocks.push(b);
        }
    }
}
