//! Loop-closure constraints declared on a tree model.

use nalgebra::Vector3;

use super::{LinkId, Model};
use crate::{Error, Result};

/// A loop closure: the point `point_a` fixed to link `a` and the point
/// `point_b` fixed to link `b` (each in its link's frame, m) must coincide
/// in the world, as at a five-bar's knee or a Minitaur leg's foot.
///
/// Solved by [`solve_loop_positions`](crate::kinematics::solve_loop_positions)
/// and [`solve_loop_velocities`](crate::kinematics::solve_loop_velocities).
#[derive(Clone, Debug, PartialEq)]
pub struct LoopClosure {
    /// First link.
    pub link_a: LinkId,
    /// Point on the first link, in its frame.
    pub point_a: Vector3<f64>,
    /// Second link.
    pub link_b: LinkId,
    /// Point on the second link, in its frame.
    pub point_b: Vector3<f64>,
}

impl Model {
    /// Declares a loop closure and the passive joints it determines, and
    /// returns the extended model (a model is read-only once shared).
    ///
    /// `passive_joints` are joint names (not mimics); the union over all
    /// closures is solved from the others. Every closure adds three scalar
    /// equations; in a planar mechanism only two of them are independent,
    /// which the solver handles (damped least squares).
    pub fn with_loop_closure(
        mut self,
        link_a: &str,
        point_a: Vector3<f64>,
        link_b: &str,
        point_b: Vector3<f64>,
        passive_joints: &[&str],
    ) -> Result<Self> {
        let (la, lb) = (self.link_id(link_a)?, self.link_id(link_b)?);
        if la == lb {
            return Err(Error::InvalidArgument {
                what: "loop closure".into(),
                expected: "two different links".into(),
                got: format!("'{link_a}' twice"),
            });
        }
        for (what, p) in [("point_a", &point_a), ("point_b", &point_b)] {
            crate::error::check_finite(what, p.as_slice())?;
        }
        for name in passive_joints {
            let i = self.q_index(name)?;
            if !self.passive.contains(&i) {
                self.passive.push(i);
            }
        }
        self.passive.sort_unstable();
        if self.passive.is_empty() {
            return Err(Error::InvalidArgument {
                what: "passive_joints".into(),
                expected: "at least one joint to solve".into(),
                got: "none".into(),
            });
        }
        self.loops.push(LoopClosure {
            link_a: la,
            point_a,
            link_b: lb,
            point_b,
        });
        Ok(self)
    }
}
