//! The output MCAP: per link the estimate (`geometry_msgs/msg/PointStamped`,
//! ROS 2 CDR), the candidate set (`foxglove.PointCloud`), the estimate and
//! the link's shapes (`foxglove.SceneUpdate`), and the link frames
//! (`foxglove.FrameTransform`), the Foxglove ones in protobuf with the
//! schemas of the `foxglove` crate.

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};

use anyhow::Result;
use foxglove::Encode;
use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, PackedElementField, Point3,
    PointCloud, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate, SpherePrimitive,
    Timestamp, TriangleListPrimitive, Vector3 as FVector3, packed_element_field::NumericType,
    scene_entity_deletion,
};
use nalgebra::{Isometry3, Vector3};
use velcontact_core::geometry::{Piece, Surface};
use velcontact_core::model::{CollisionShape, Link};

use super::outfile::OutWriter;
use crate::pipeline::{Prepared, Row, Sink, StepCandidates};

/// The `ros2msg` definition of a stamped `geometry_msgs` message of three
/// doubles: a header, then the field `$field` of type `$ty` (`Point`,
/// `Vector3`), with the definitions they use.
macro_rules! stamped_xyz {
    ($ty:literal, $field:literal) => {
        concat!(
            "std_msgs/Header header\ngeometry_msgs/",
            $ty,
            " ",
            $field,
            "\n",
            "================================================================================\n",
            "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
            "================================================================================\n",
            "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n",
            "================================================================================\n",
            "MSG: geometry_msgs/",
            $ty,
            "\nfloat64 x\nfloat64 y\nfloat64 z\n"
        )
    };
}

/// `geometry_msgs/msg/PointStamped` in `ros2msg` form.
pub const POINT_STAMPED: &str = stamped_xyz!("Point", "point");

/// `geometry_msgs/msg/Vector3Stamped` in `ros2msg` form.
pub const VECTOR3_STAMPED: &str = stamped_xyz!("Vector3", "vector");

/// CDR of a `geometry_msgs/msg/PointStamped` (or of a `Vector3Stamped`,
/// whose layout is the same).
pub fn point_stamped(t_ns: i64, frame: &str, p: &Vector3<f64>) -> Vec<u8> {
    let mut b = vec![0u8, 1, 0, 0];
    b.extend_from_slice(&(t_ns.div_euclid(1_000_000_000) as i32).to_le_bytes());
    b.extend_from_slice(&(t_ns.rem_euclid(1_000_000_000) as u32).to_le_bytes());
    b.extend_from_slice(&(frame.len() as u32 + 1).to_le_bytes());
    b.extend_from_slice(frame.as_bytes());
    b.push(0);
    while (b.len() - 4) % 8 != 0 {
        b.push(0);
    }
    for v in p.iter() {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

pub(crate) fn stamp(t_ns: i64) -> Timestamp {
    let t = t_ns.max(0);
    Timestamp::new(
        (t / 1_000_000_000).min(u32::MAX as i64) as u32,
        (t % 1_000_000_000) as u32,
    )
}

pub(crate) fn pose(h: &Isometry3<f64>) -> Pose {
    let q = h.rotation.quaternion();
    Pose {
        position: Some(FVector3 {
            x: h.translation.x,
            y: h.translation.y,
            z: h.translation.z,
        }),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

pub(crate) fn v3(x: f64, y: f64, z: f64) -> Option<FVector3> {
    Some(FVector3 { x, y, z })
}

const SURFACE_COLOR: Color = Color {
    r: 0.6,
    g: 0.65,
    b: 0.7,
    a: 0.5,
};
pub(crate) const ESTIMATE_COLOR: Color = Color {
    r: 0.9,
    g: 0.2,
    b: 0.1,
    a: 1.0,
};

pub(crate) fn encode<T: Encode>(m: &T, buf: &mut Vec<u8>) -> Result<()> {
    buf.clear();
    m.encode(buf)
        .map_err(|e| anyhow::anyhow!("encoding a Foxglove message: {e}"))
}

/// The link's shapes (collision primitives; mesh elements as the
/// triangles of their surface) as a scene entity in the link frame.
pub(crate) fn surface_entity(link: &Link, surface: &Surface, t_ns: i64, name: &str) -> SceneEntity {
    let mut e = SceneEntity {
        timestamp: Some(stamp(t_ns)),
        frame_id: name.to_string(),
        id: format!("{name}/surface"),
        frame_locked: true,
        ..Default::default()
    };
    let mut meshes = false;
    for c in &link.collisions {
        let o = Some(pose(&c.origin));
        match &c.shape {
            CollisionShape::Box { size } => e.cubes.push(CubePrimitive {
                pose: o,
                size: v3(size.x, size.y, size.z),
                color: Some(SURFACE_COLOR),
            }),
            CollisionShape::Cylinder { radius, length } => e.cylinders.push(CylinderPrimitive {
                pose: o,
                size: v3(2.0 * radius, 2.0 * radius, *length),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(SURFACE_COLOR),
            }),
            CollisionShape::Sphere { radius } => e.spheres.push(SpherePrimitive {
                pose: o,
                size: v3(2.0 * radius, 2.0 * radius, 2.0 * radius),
                color: Some(SURFACE_COLOR),
            }),
            CollisionShape::Capsule { radius, length } => {
                e.cylinders.push(CylinderPrimitive {
                    pose: o,
                    size: v3(2.0 * radius, 2.0 * radius, *length),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(SURFACE_COLOR),
                });
                for s in [-0.5, 0.5] {
                    let h = c.origin * Isometry3::translation(0.0, 0.0, s * length);
                    e.spheres.push(SpherePrimitive {
                        pose: Some(pose(&h)),
                        size: v3(2.0 * radius, 2.0 * radius, 2.0 * radius),
                        color: Some(SURFACE_COLOR),
                    });
                }
            }
            CollisionShape::Mesh { .. } => meshes = true,
        }
    }
    if meshes {
        // The mesh elements' triangles (the surface's exact pieces, in the
        // link frame), once, as one indexed triangle list: a shared vertex
        // is sent once.
        let is_mesh = |el: u32| {
            link.collisions
                .get(el as usize)
                .is_some_and(|c| matches!(c.shape, CollisionShape::Mesh { .. }))
        };
        let mut tri = TriangleListPrimitive {
            pose: Some(pose(&Isometry3::identity())),
            color: Some(SURFACE_COLOR),
            ..Default::default()
        };
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        for piece in surface.pieces() {
            if let Piece::Triangle {
                vertices, element, ..
            } = piece
            {
                if !is_mesh(*element) {
                    continue;
                }
                for v in vertices {
                    let key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
                    let next = tri.points.len() as u32;
                    let i = *index.entry(key).or_insert_with(|| {
                        tri.points.push(Point3 {
                            x: v.x,
                            y: v.y,
                            z: v.z,
                        });
                        next
                    });
                    tri.indices.push(i);
                }
            }
        }
        if !tri.indices.is_empty() {
            e.triangles.push(tri);
        }
    }
    e
}

/// Where the output MCAP goes: a regular file, which the writer seeks in
/// to patch each chunk's header, or a stream (standard output, a FIFO),
/// for which it buffers each chunk instead.
pub enum McapSink {
    /// A regular file.
    Seek(OutWriter),
    /// A stream.
    Stream(mcap::write::NoSeek<OutWriter>),
}

impl McapSink {
    /// The sink for a writer: `seekable` for a regular file.
    pub fn new(w: OutWriter, seekable: bool) -> Self {
        if seekable {
            McapSink::Seek(w)
        } else {
            McapSink::Stream(mcap::write::NoSeek::new(w))
        }
    }

    pub(crate) fn into_inner(self) -> OutWriter {
        match self {
            McapSink::Seek(w) => w,
            McapSink::Stream(n) => n.into_inner(),
        }
    }

    pub(crate) fn seekable(&self) -> bool {
        matches!(self, McapSink::Seek(_))
    }
}

impl Write for McapSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            McapSink::Seek(w) => w.write(buf),
            McapSink::Stream(w) => w.write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            McapSink::Seek(w) => w.flush(),
            McapSink::Stream(w) => w.flush(),
        }
    }
}

impl Seek for McapSink {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match self {
            McapSink::Seek(w) => w.seek(pos),
            McapSink::Stream(w) => w.seek(pos),
        }
    }
}

/// An output MCAP's writer (zstd chunks, the `ros2` profile; a stream
/// written without seeking) and the sequence numbers of its messages.
pub(crate) struct McapStream {
    pub(crate) w: mcap::Writer<McapSink>,
    seq: u32,
}

impl McapStream {
    /// Starts an MCAP on `sink`.
    pub(crate) fn create(sink: McapSink) -> Result<Self> {
        let seekable = sink.seekable();
        let w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("ros2")
            .library(concat!("velcontact ", env!("CARGO_PKG_VERSION")))
            .disable_seeking(!seekable)
            .create(sink)?;
        Ok(Self { w, seq: 0 })
    }

    /// Adds the schema of `geometry_msgs/msg/PointStamped`.
    pub(crate) fn point_stamped_schema(&mut self) -> Result<u16> {
        Ok(self.w.add_schema(
            "geometry_msgs/msg/PointStamped",
            "ros2msg",
            POINT_STAMPED.as_bytes(),
        )?)
    }

    /// Adds the schema of `geometry_msgs/msg/Vector3Stamped`.
    pub(crate) fn vector3_stamped_schema(&mut self) -> Result<u16> {
        Ok(self.w.add_schema(
            "geometry_msgs/msg/Vector3Stamped",
            "ros2msg",
            VECTOR3_STAMPED.as_bytes(),
        )?)
    }

    /// Adds the schema of the Foxglove message `T`.
    pub(crate) fn foxglove_schema<T: Encode>(&mut self) -> Result<u16> {
        let s = T::get_schema().expect("foxglove messages have schemas");
        Ok(self.w.add_schema(&s.name, &s.encoding, &s.data)?)
    }

    /// Writes one message on `channel` at `t_ns` (log and publish time).
    pub(crate) fn put(&mut self, channel: u16, t_ns: i64, data: &[u8]) -> Result<()> {
        let ns = t_ns.max(0) as u64;
        self.w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.seq,
                log_time: ns,
                publish_time: ns,
            },
            data,
        )?;
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Writes the summary, flushes and syncs, reporting a failed flush (a
    /// full disk) instead of dropping it, so the caller never renames a
    /// half file into place.
    pub(crate) fn finish(mut self) -> Result<()> {
        self.w.finish()?;
        self.w.into_inner().into_inner().finish()
    }
}

/// An MCAP being written.
pub struct McapOut<'p> {
    w: McapStream,
    prepared: &'p Prepared,
    names: Vec<String>,
    root: String,
    contact: Vec<u16>,
    cloud: Vec<u16>,
    scene: Vec<u16>,
    tf: u16,
    surface_sent: Vec<bool>,
    had_estimate: Vec<bool>,
    buf: Vec<u8>,
    cloud_bytes: Vec<u8>,
}

impl<'p> McapOut<'p> {
    /// Starts an MCAP on `sink` with the channels of `links`.
    pub fn create(sink: McapSink, prepared: &'p Prepared, links: &[&str]) -> Result<Self> {
        let mut out = McapStream::create(sink)?;
        let ps = out.point_stamped_schema()?;
        let pc = out.foxglove_schema::<PointCloud>()?;
        let su = out.foxglove_schema::<SceneUpdate>()?;
        let ft = out.foxglove_schema::<FrameTransform>()?;
        let w = &mut out.w;
        let meta = BTreeMap::new();
        let (mut contact, mut cloud, mut scene) = (Vec::new(), Vec::new(), Vec::new());
        for l in links {
            contact.push(w.add_channel(ps, &format!("/velcontact/{l}/contact"), "cdr", &meta)?);
            cloud.push(w.add_channel(
                pc,
                &format!("/velcontact/{l}/candidates"),
                "protobuf",
                &meta,
            )?);
            scene.push(w.add_channel(su, &format!("/velcontact/{l}/scene"), "protobuf", &meta)?);
        }
        let tf = w.add_channel(ft, "/tf_velcontact", "protobuf", &meta)?;
        let root = prepared.model.links()[0].name.clone();
        Ok(Self {
            w: out,
            prepared,
            names: links.iter().map(|s| s.to_string()).collect(),
            root,
            contact,
            cloud,
            scene,
            tf,
            surface_sent: vec![false; links.len()],
            had_estimate: vec![false; links.len()],
            buf: Vec::new(),
            cloud_bytes: Vec::new(),
        })
    }

    fn put(&mut self, channel: u16, t_ns: i64, data: &[u8]) -> Result<()> {
        self.w.put(channel, t_ns, data)
    }

    /// Writes one row: the link frame, and in contact the candidates, the
    /// estimate and the scene.
    pub fn step(
        &mut self,
        r: &Row,
        link_pose: &Isometry3<f64>,
        cands: &StepCandidates,
    ) -> Result<()> {
        let li = r.link;
        let name = self.names[li].clone();
        let mut buf = std::mem::take(&mut self.buf);
        let tf = FrameTransform {
            timestamp: Some(stamp(r.t_ns)),
            parent_frame_id: self.root.clone(),
            child_frame_id: name.clone(),
            translation: v3(
                link_pose.translation.x,
                link_pose.translation.y,
                link_pose.translation.z,
            ),
            rotation: pose(link_pose).orientation,
        };
        encode(&tf, &mut buf)?;
        self.put(self.tf, r.t_ns, &buf)?;
        let mut update = SceneUpdate::default();
        if !self.surface_sent[li] {
            let (id, loc) = &self.prepared.links[li];
            let link = &self.prepared.model.links()[id.index()];
            update
                .entities
                .push(surface_entity(link, loc.surface(), r.t_ns, &name));
            self.surface_sent[li] = true;
        }
        if r.in_contact {
            self.cloud_bytes.clear();
            for (c, cn) in cands.points().zip(cands.normal_velocity()) {
                for v in [c.x as f32, c.y as f32, c.z as f32, cn as f32] {
                    self.cloud_bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
            let field = |n: &str, o: u32| PackedElementField {
                name: n.into(),
                offset: o,
                r#type: NumericType::Float32 as i32,
            };
            let pc = PointCloud {
                timestamp: Some(stamp(r.t_ns)),
                frame_id: name.clone(),
                pose: Some(pose(&Isometry3::identity())),
                point_stride: 16,
                fields: vec![
                    field("x", 0),
                    field("y", 4),
                    field("z", 8),
                    field("normal_velocity", 12),
                ],
                data: foxglove::bytes::Bytes::copy_from_slice(&self.cloud_bytes),
            };
            encode(&pc, &mut buf)?;
            self.put(self.cloud[li], r.t_ns, &buf)?;
        }
        if let Some(e) = r.local {
            self.put(self.contact[li], r.t_ns, &point_stamped(r.t_ns, &name, &e))?;
            let d = 4.0 * self.prepared.links[li].1.surface().spacing();
            update.entities.push(SceneEntity {
                timestamp: Some(stamp(r.t_ns)),
                frame_id: name.clone(),
                id: format!("{name}/estimate"),
                frame_locked: true,
                spheres: vec![SpherePrimitive {
                    pose: Some(pose(&Isometry3::translation(e.x, e.y, e.z))),
                    size: v3(d, d, d),
                    color: Some(ESTIMATE_COLOR),
                }],
                ..Default::default()
            });
            self.had_estimate[li] = true;
        } else if self.had_estimate[li] {
            update.deletions.push(SceneEntityDeletion {
                timestamp: Some(stamp(r.t_ns)),
                r#type: scene_entity_deletion::Type::MatchingId as i32,
                id: format!("{name}/estimate"),
            });
            self.had_estimate[li] = false;
        }
        if !update.entities.is_empty() || !update.deletions.is_empty() {
            encode(&update, &mut buf)?;
            self.put(self.scene[li], r.t_ns, &buf)?;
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

impl Sink for McapOut<'_> {
    fn step(&mut self, row: &Row, pose: &Isometry3<f64>, cands: &StepCandidates) -> Result<()> {
        McapOut::step(self, row, pose, cands)
    }
}
