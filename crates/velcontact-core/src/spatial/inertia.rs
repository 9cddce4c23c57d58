//! Rigid-body spatial inertia by its ten parameters, the form the dynamics
//! use (a 6x6 matrix product would do nine times the arithmetic).

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3};

use super::{Twist, Wrench};

/// A rigid-body spatial inertia by its parameters about a frame's origin:
/// mass `m`, first moment `h = m c`, rotational inertia `io` about the
/// origin. As a 6x6 matrix for `[v; w]`: `[[m I, -hat(h)], [hat(h), io]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub m: f64,
    /// First moment `m c` (kg m).
    pub h: Vector3<f64>,
    /// Rotational inertia about the origin (kg m^2).
    pub io: Matrix3<f64>,
}

impl Inertia {
    /// From the 6x6 matrix form.
    pub fn from_matrix(m6: &Matrix6<f64>) -> Self {
        let hh = m6.fixed_view::<3, 3>(3, 0);
        Self {
            m: m6[(0, 0)],
            h: Vector3::new(hh[(2, 1)], hh[(0, 2)], hh[(1, 0)]),
            io: m6.fixed_view::<3, 3>(3, 3).into_owned(),
        }
    }

    /// The 6x6 matrix form.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let hh = super::hat(&self.h);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.m));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hh));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&hh);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.io);
        out
    }

    /// The momentum `M V = [m v - h x w; h x v + io w]`.
    #[inline]
    pub fn apply(&self, v: &Twist) -> Wrench {
        Wrench::new(
            v.linear * self.m - self.h.cross(&v.angular),
            self.h.cross(&v.linear) + self.io * v.angular,
        )
    }

    /// The same body's inertia about the parent frame, for `h_pb = H_parent,body`:
    /// `c' = R c + t`, `I_o' = R I_c R^T + m (|c'|^2 I - c' c'^T)` with
    /// `I_c = I_o - m (|c|^2 I - c c^T)`, written with `h = m c`.
    #[inline]
    pub fn transformed(&self, h_pb: &Isometry3<f64>) -> Inertia {
        let r = h_pb.rotation.to_rotation_matrix().into_inner();
        let t = h_pb.translation.vector;
        let parallel = |h: &Vector3<f64>| {
            if self.m > 0.0 {
                (Matrix3::identity() * h.norm_squared() - h * h.transpose()) / self.m
            } else {
                Matrix3::zeros()
            }
        };
        let ic = self.io - parallel(&self.h);
        let h2 = r * self.h + t * self.m;
        Inertia {
            m: self.m,
            h: h2,
            io: r * ic * r.transpose() + parallel(&h2),
        }
    }

    /// Adds `o` (both about the same origin, in the same frame).
    pub(crate) fn add(&mut self, o: &Inertia) {
        self.m += o.m;
        self.h += o.h;
        self.io += o.io;
    }
}
