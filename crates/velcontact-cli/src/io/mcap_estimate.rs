//! The output MCAP of the run-time estimator (`--link auto`, `--detect`):
//! which link is touched, where and how hard, for Foxglove and ROS tools.
//!
//! Channels:
//! * `/velcontact/contact`: each contact as `geometry_msgs/msg/PointStamped`
//!   in its link's frame (the frame id names the link);
//! * `/velcontact/force`: its force on the link as
//!   `geometry_msgs/msg/Vector3Stamped`, world frame (the root link), N;
//! * `/velcontact/scene`: `foxglove.SceneUpdate`, the links' collision
//!   shapes once, then per contact a sphere at the point (red when sure,
//!   amber when ambiguous, grey when lost) and an arrow of the force whose
//!   head is at the point, [`ARROW_M_PER_N`] long per newton; entities of
//!   a contact that ended are deleted;
//! * `/tf_velcontact`: `foxglove.FrameTransform` of every estimator link.

use std::collections::BTreeMap;

use anyhow::Result;
use foxglove::messages::{
    ArrowPrimitive, Color, FrameTransform, SceneEntity, SceneEntityDeletion, SceneUpdate,
    SpherePrimitive, scene_entity_deletion,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use velcontact_core::estimator::{ContactEstimate, ContactEstimator, EstimateFlag, StepInput};
use velcontact_core::kinematics::{Data, forward_kinematics};
use velcontact_core::model::{LinkId, Model};

use super::mcap_out::{
    ESTIMATE_COLOR, McapSink, McapStream, encode, point_stamped, pose, stamp, surface_entity, v3,
};

/// The force arrow's length per newton (m/N): 10 N draws 5 cm, about a
/// link's width on an arm.
pub const ARROW_M_PER_N: f64 = 0.005;

/// The longest arrow drawn (m), so an impact's spike stays on screen.
const ARROW_MAX: f64 = 0.5;

/// The sphere at a contact (m).
const POINT_DIAMETER: f64 = 0.012;

const AMBIGUOUS_COLOR: Color = Color {
    r: 1.0,
    g: 0.65,
    b: 0.0,
    a: 1.0,
};
const LOST_COLOR: Color = Color {
    r: 0.5,
    g: 0.5,
    b: 0.5,
    a: 0.6,
};

/// The estimator's MCAP being written.
pub struct EstimateMcap<'m> {
    w: McapStream,
    model: &'m Model,
    est: &'m ContactEstimator,
    data: Data,
    contact: u16,
    force: u16,
    scene: u16,
    tf: u16,
    root: String,
    surfaces_sent: bool,
    /// Contact slots drawn at the previous step.
    drawn: usize,
    buf: Vec<u8>,
}

impl<'m> EstimateMcap<'m> {
    /// Starts an MCAP on `sink` for the estimator `est` over `model`.
    pub fn create(sink: McapSink, model: &'m Model, est: &'m ContactEstimator) -> Result<Self> {
        let mut out = McapStream::create(sink)?;
        let ps = out.point_stamped_schema()?;
        let vs = out.vector3_stamped_schema()?;
        let su = out.foxglove_schema::<SceneUpdate>()?;
        let ft = out.foxglove_schema::<FrameTransform>()?;
        let w = &mut out.w;
        let meta = BTreeMap::new();
        let contact = w.add_channel(ps, "/velcontact/contact", "cdr", &meta)?;
        let force = w.add_channel(vs, "/velcontact/force", "cdr", &meta)?;
        let scene = w.add_channel(su, "/velcontact/scene", "protobuf", &meta)?;
        let tf = w.add_channel(ft, "/tf_velcontact", "protobuf", &meta)?;
        Ok(Self {
            w: out,
            model,
            est,
            data: Data::new(model),
            contact,
            force,
            scene,
            tf,
            root: model.links()[0].name.clone(),
            surfaces_sent: false,
            drawn: 0,
            buf: Vec::new(),
        })
    }

    fn put(&mut self, channel: u16, t_ns: i64, data: &[u8]) -> Result<()> {
        self.w.put(channel, t_ns, data)
    }

    fn link_name(&self, l: LinkId) -> &str {
        &self.model.link(l).name
    }

    /// Writes one step: the link frames, and each contact's point, force
    /// and drawing.
    pub fn step(
        &mut self,
        t_ns: i64,
        input: &StepInput<'_>,
        contacts: &[ContactEstimate],
    ) -> Result<()> {
        forward_kinematics(
            self.model,
            &mut self.data,
            input.q,
            input.base_pose.as_ref(),
        )?;
        let mut buf = std::mem::take(&mut self.buf);
        for &l in self.est.links() {
            let h = self.data.link_pose(self.model, l);
            let tf = FrameTransform {
                timestamp: Some(stamp(t_ns)),
                parent_frame_id: self.root.clone(),
                child_frame_id: self.link_name(l).to_string(),
                translation: v3(h.translation.x, h.translation.y, h.translation.z),
                rotation: pose(&h).orientation,
            };
            encode(&tf, &mut buf)?;
            self.put(self.tf, t_ns, &buf)?;
        }
        let mut update = SceneUpdate::default();
        if !self.surfaces_sent {
            for (&l, surface) in self.est.links().iter().zip(self.est.surfaces()) {
                let name = self.link_name(l).to_string();
                update
                    .entities
                    .push(surface_entity(self.model.link(l), surface, t_ns, &name));
            }
            self.surfaces_sent = true;
        }
        for (i, c) in contacts.iter().enumerate() {
            let name = self.link_name(c.link).to_string();
            self.put(self.contact, t_ns, &point_stamped(t_ns, &name, &c.point))?;
            let color = match c.flag {
                EstimateFlag::Ambiguous => AMBIGUOUS_COLOR,
                EstimateFlag::Lost => LOST_COLOR,
                _ => ESTIMATE_COLOR,
            };
            let p = c.point_world;
            let mut e = SceneEntity {
                timestamp: Some(stamp(t_ns)),
                frame_id: self.root.clone(),
                id: format!("contact/{i}"),
                spheres: vec![SpherePrimitive {
                    pose: Some(pose(&Isometry3::translation(p.x, p.y, p.z))),
                    size: v3(POINT_DIAMETER, POINT_DIAMETER, POINT_DIAMETER),
                    color: Some(color),
                }],
                ..Default::default()
            };
            if let Some(f) = c.force {
                self.put(self.force, t_ns, &point_stamped(t_ns, &self.root, &f))?;
                if let Some(a) = arrow(&p, &f, color) {
                    e.arrows.push(a);
                }
            }
            update.entities.push(e);
        }
        for i in contacts.len()..self.drawn {
            update.deletions.push(SceneEntityDeletion {
                timestamp: Some(stamp(t_ns)),
                r#type: scene_entity_deletion::Type::MatchingId as i32,
                id: format!("contact/{i}"),
            });
        }
        self.drawn = contacts.len();
        if !update.entities.is_empty() || !update.deletions.is_empty() {
            encode(&update, &mut buf)?;
            self.put(self.scene, t_ns, &buf)?;
        }
        self.buf = buf;
        Ok(())
    }

    /// Writes the summary, flushes and syncs, reporting a failed flush (a
    /// full disk) instead of dropping it, so the caller never renames a
    /// half file into place.
    pub fn finish(self) -> Result<()> {
        self.w.finish()
    }
}

/// The arrow of force `f` (N, world) whose head touches `p` (world): its
/// tail at `p - f s`, pointing along `f` (the arrow's +x), `s` =
/// [`ARROW_M_PER_N`] up to [`ARROW_MAX`]; none for a force under 1 mN.
fn arrow(p: &Vector3<f64>, f: &Vector3<f64>, color: Color) -> Option<ArrowPrimitive> {
    let n = f.norm();
    if n.is_nan() || n <= 1e-3 {
        return None;
    }
    let len = (n * ARROW_M_PER_N).min(ARROW_MAX);
    let dir = f / n;
    let rot = UnitQuaternion::rotation_between(&Vector3::x(), &dir).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    });
    let tail = p - dir * len;
    let head = (0.3 * len).min(0.03);
    Some(ArrowPrimitive {
        pose: Some(pose(&Isometry3::from_parts(tail.into(), rot))),
        shaft_length: len - head,
        shaft_diameter: 0.004,
        head_length: head,
        head_diameter: 0.01,
        color: Some(color),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arrow_ends_at_the_point_along_the_force() {
        let p = Vector3::new(0.1, -0.2, 0.3);
        for f in [
            Vector3::new(3.0, 4.0, 0.0),
            Vector3::new(-2.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, -500.0),
        ] {
            let a = arrow(&p, &f, ESTIMATE_COLOR).unwrap();
            let pose = a.pose.unwrap();
            let (t, q) = (pose.position.unwrap(), pose.orientation.unwrap());
            let rot =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
            let len = a.shaft_length + a.head_length;
            let head = Vector3::new(t.x, t.y, t.z) + rot * Vector3::x() * len;
            assert!((head - p).norm() < 1e-12, "{f}");
            assert!((rot * Vector3::x() - f.normalize()).norm() < 1e-12);
            assert!((len - (f.norm() * ARROW_M_PER_N).min(ARROW_MAX)).abs() < 1e-12);
        }
        assert!(arrow(&p, &Vector3::zeros(), ESTIMATE_COLOR).is_none());
    }
}
