//! Building a [`Model`] from a URDF document with `urdf-rs`.

use std::collections::HashMap;

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::collision::{CollisionElement, CollisionShape, Inertial, MeshResolver};
use super::joint::{Joint, JointCoordinate, JointKind, JointLimits};
use super::{Link, LoadOptions, Model};
use crate::{Error, Result};

/// What urdf-rs cannot tell us: which `<limit>` attributes were written.
/// urdf-rs fills a missing `<limit>` with `lower = upper = 0`.
#[derive(Default, Clone, Copy)]
struct WrittenLimits {
    lower: Option<f64>,
    upper: Option<f64>,
    velocity: Option<f64>,
    effort: Option<f64>,
}

fn urdf_err(origin: &str, message: impl Into<String>) -> Error {
    Error::Urdf {
        origin: origin.to_string(),
        message: message.into(),
    }
}

/// Scans the raw XML for the joints' document order and written limits.
fn prescan(xml: &str, origin: &str) -> Result<(Vec<String>, HashMap<String, WrittenLimits>)> {
    let doc =
        roxmltree::Document::parse(xml).map_err(|e| urdf_err(origin, format!("XML error: {e}")))?;
    let robot = doc.root_element();
    if robot.tag_name().name() != "robot" {
        return Err(urdf_err(
            origin,
            format!(
                "expected a <robot> root element, got <{}>",
                robot.tag_name().name()
            ),
        ));
    }
    let mut order = Vec::new();
    let mut limits = HashMap::new();
    for j in robot.children().filter(|n| n.has_tag_name("joint")) {
        let name = j.attribute("name").unwrap_or_default().to_string();
        let mut w = WrittenLimits::default();
        if let Some(l) = j.children().find(|n| n.has_tag_name("limit")) {
            let parse = |attr: &str| -> Result<Option<f64>> {
                l.attribute(attr)
                    .map(|v| {
                        v.trim().parse::<f64>().map_err(|_| {
                            urdf_err(
                                origin,
                                format!(
                                    "joint '{name}': <limit {attr}> expected a number, got '{v}'"
                                ),
                            )
                        })
                    })
                    .transpose()
            };
            w = WrittenLimits {
                lower: parse("lower")?,
                upper: parse("upper")?,
                velocity: parse("velocity")?,
                effort: parse("effort")?,
            };
        }
        limits.insert(name.clone(), w);
        order.push(name);
    }
    Ok((order, limits))
}

fn pose(p: &urdf_rs::Pose, origin: &str, what: &str) -> Result<Isometry3<f64>> {
    let (x, r) = (p.xyz.0, p.rpy.0);
    if x.iter().chain(r.iter()).any(|v| !v.is_finite()) {
        return Err(urdf_err(
            origin,
            format!("{what}: expected finite <origin> values, got xyz={x:?} rpy={r:?}"),
        ));
    }
    // URDF rpy is fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r).
    let rot = UnitQuaternion::from_euler_angles(r[0], r[1], r[2]);
    Ok(Isometry3::from_parts(
        Translation3::new(x[0], x[1], x[2]),
        rot,
    ))
}

fn collision(c: &urdf_rs::Collision, origin: &str, link: &str) -> Result<CollisionElement> {
    let what = format!("link '{link}' <collision>");
    let positive = |v: f64, attr: &str| -> Result<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(urdf_err(
                origin,
                format!("{what}: {attr} expected a positive finite number, got {v}"),
            ))
        }
    };
    let shape = match &c.geometry {
        urdf_rs::Geometry::Box { size } => CollisionShape::Box {
            size: Vector3::new(
                positive(size[0], "box size x")?,
                positive(size[1], "box size y")?,
                positive(size[2], "box size z")?,
            ),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => CollisionShape::Cylinder {
            radius: positive(*radius, "cylinder radius")?,
            length: positive(*length, "cylinder length")?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => CollisionShape::Capsule {
            radius: positive(*radius, "capsule radius")?,
            length: positive(*length, "capsule length")?,
        },
        urdf_rs::Geometry::Sphere { radius } => CollisionShape::Sphere {
            radius: positive(*radius, "sphere radius")?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let s = scale.map(|s| s.0).unwrap_or([1.0, 1.0, 1.0]);
            if s.iter().any(|v| !v.is_finite() || *v == 0.0) {
                return Err(urdf_err(
                    origin,
                    format!("{what}: mesh scale expected finite non-zero values, got {s:?}"),
                ));
            }
            CollisionShape::Mesh {
                filename: filename.clone(),
                scale: Vector3::from(s),
            }
        }
    };
    Ok(CollisionElement {
        name: c.name.clone(),
        origin: pose(&c.origin, origin, &what)?,
        shape,
    })
}

fn inertial(l: &urdf_rs::Link, origin: &str) -> Result<Option<Inertial>> {
    let i = &l.inertial;
    let m = i.mass.value;
    let t = &i.inertia;
    if m == 0.0
        && [t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz]
            .iter()
            .all(|v| *v == 0.0)
    {
        return Ok(None);
    }
    if !m.is_finite() || m < 0.0 {
        return Err(urdf_err(
            origin,
            format!(
                "link '{}' <mass value> expected a non-negative number, got {m}",
                l.name
            ),
        ));
    }
    let inertia = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    Ok(Some(Inertial {
        mass: m,
        origin: pose(&i.origin, origin, &format!("link '{}' <inertial>", l.name))?,
        inertia,
    }))
}

/// Builds the model (see the module docs of [`super`] for the structure).
pub(super) fn build(xml: &str, origin: &str, options: &LoadOptions) -> Result<Model> {
    let (doc_order, written) = prescan(xml, origin)?;
    let robot = urdf_rs::read_from_string(xml).map_err(|e| urdf_err(origin, e.to_string()))?;

    if robot.links.is_empty() {
        return Err(urdf_err(origin, "expected at least one <link>, got none"));
    }
    let mut link_pos: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_pos.insert(l.name.as_str(), i).is_some() {
            return Err(urdf_err(
                origin,
                format!("link name '{}' appears twice", l.name),
            ));
        }
    }
    // urdf-rs keeps joints in document order; index them by name.
    let mut joint_pos: HashMap<&str, usize> = HashMap::new();
    for (i, j) in robot.joints.iter().enumerate() {
        if joint_pos.insert(j.name.as_str(), i).is_some() {
            return Err(urdf_err(
                origin,
                format!("joint name '{}' appears twice", j.name),
            ));
        }
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !link_pos.contains_key(l.as_str()) {
                return Err(urdf_err(
                    origin,
                    format!("joint '{}': {role} link '{l}' is not defined", j.name),
                ));
            }
        }
    }
    let mut parent_of: HashMap<&str, usize> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
    for (i, j) in robot.joints.iter().enumerate() {
        if let Some(prev) = parent_of.insert(j.child.link.as_str(), i) {
            return Err(urdf_err(
                origin,
                format!(
                    "link '{}' is the child of two joints ('{}' and '{}'); URDF describes trees: \
                     declare closed loops with Model::with_loop_closure instead",
                    j.child.link, robot.joints[prev].name, j.name
                ),
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(i);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_of.contains_key(n))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(urdf_err(
                origin,
                "expected one root link, got none (the joints form a cycle)",
            ));
        }
        many => {
            return Err(urdf_err(
                origin,
                format!(
                    "expected one root link, got {}: {}",
                    many.len(),
                    many.join(", ")
                ),
            ));
        }
    };

    // q indices: movable, non-mimic joints in document order.
    let movable = |j: &urdf_rs::Joint| {
        matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic
        )
    };
    let mut q_names = Vec::new();
    let mut q_of: HashMap<&str, usize> = HashMap::new();
    for name in &doc_order {
        let Some(&i) = joint_pos.get(name.as_str()) else {
            continue;
        };
        let j = &robot.joints[i];
        if movable(j) && j.mimic.is_none() {
            q_of.insert(j.name.as_str(), q_names.len());
            q_names.push(j.name.clone());
        }
    }
    // The document order and the limits come from a second XML reader; a
    // name the two read differently (XML normalizes tabs and line breaks
    // in attributes, and not every reader does) would lose its joint.
    if let Some(j) = robot
        .joints
        .iter()
        .find(|j| movable(j) && j.mimic.is_none() && !q_of.contains_key(j.name.as_str()))
    {
        return Err(urdf_err(
            origin,
            format!(
                "joint {:?}: its name reads differently to the two XML readers (a tab or line break in it?); \
                 expected a name of printable characters and spaces",
                j.name
            ),
        ));
    }

    // Resolves a mimic chain to (q index, multiplier, offset).
    let resolve_mimic = |start: &urdf_rs::Joint| -> Result<(usize, f64, f64, String)> {
        let (mut mult, mut off) = (1.0, 0.0);
        let mut cur = start;
        let leader_name = start
            .mimic
            .as_ref()
            .map(|m| m.joint.clone())
            .unwrap_or_default();
        for _ in 0..=robot.joints.len() {
            let Some(m) = &cur.mimic else {
                let idx = q_of[cur.name.as_str()];
                return Ok((idx, mult, off, leader_name));
            };
            let (a, b) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
            // theta_cur = a * theta_next + b, and theta_next = mult' ...: compose.
            off += mult * b;
            mult *= a;
            let Some(&ni) = joint_pos.get(m.joint.as_str()) else {
                return Err(urdf_err(
                    origin,
                    format!(
                        "joint '{}': <mimic joint='{}'> names no joint",
                        cur.name, m.joint
                    ),
                ));
            };
            cur = &robot.joints[ni];
            if !movable(cur) {
                return Err(urdf_err(
                    origin,
                    format!(
                        "joint '{}': <mimic> follows '{}', which is not movable",
                        start.name, cur.name
                    ),
                ));
            }
        }
        Err(urdf_err(
            origin,
            format!("joint '{}': <mimic> joints form a cycle", start.name),
        ))
    };

    let mut joints: Vec<Joint> = Vec::new();
    let mut links: Vec<Option<Link>> = vec![None; robot.links.len()];
    let mut fixed_joints = Vec::new();
    let r = link_pos[root];
    links[r] = Some(Link {
        name: root.to_string(),
        body: 0,
        placement: Isometry3::identity(),
        parent_joint: None,
        collisions: Vec::new(),
        inertial: None,
    });
    // Depth-first from the root, children in document order: parents first.
    let mut stack: Vec<&str> = vec![root];
    while let Some(parent) = stack.pop() {
        let (pbody, pplace) = {
            let l = links[link_pos[parent]]
                .as_ref()
                .expect("parent visited first");
            (l.body, l.placement)
        };
        let kids = children.get(parent).cloned().unwrap_or_default();
        let depth_first_next = stack.len();
        for &ji in &kids {
            let j = &robot.joints[ji];
            let what = format!("joint '{}'", j.name);
            let placement = pplace * pose(&j.origin, origin, &what)?;
            let child = j.child.link.as_str();
            let (body, link_placement) = match j.joint_type {
                urdf_rs::JointType::Fixed => {
                    fixed_joints.push(j.name.clone());
                    (pbody, placement)
                }
                urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic => {
                    let kind = match j.joint_type {
                        urdf_rs::JointType::Revolute => JointKind::Revolute,
                        urdf_rs::JointType::Continuous => JointKind::Continuous,
                        _ => JointKind::Prismatic,
                    };
                    let a = Vector3::from(j.axis.xyz.0);
                    if !a.iter().all(|v| v.is_finite()) || a.norm() < 1e-12 {
                        return Err(urdf_err(
                            origin,
                            format!(
                                "{what}: <axis xyz> expected a non-zero finite vector, got {:?}",
                                j.axis.xyz.0
                            ),
                        ));
                    }
                    let coordinate = if j.mimic.is_some() {
                        let (index, multiplier, offset, leader) = resolve_mimic(j)?;
                        JointCoordinate::Mimic {
                            index,
                            multiplier,
                            offset,
                            leader,
                        }
                    } else {
                        JointCoordinate::Independent {
                            index: q_of[j.name.as_str()],
                        }
                    };
                    let w = written.get(&j.name).copied().unwrap_or_default();
                    let mut limits = JointLimits {
                        lower: w.lower.unwrap_or(f64::NEG_INFINITY),
                        upper: w.upper.unwrap_or(f64::INFINITY),
                        velocity: w.velocity.unwrap_or(f64::INFINITY),
                        effort: w.effort.unwrap_or(f64::INFINITY),
                    };
                    if kind == JointKind::Continuous {
                        limits.lower = f64::NEG_INFINITY;
                        limits.upper = f64::INFINITY;
                    }
                    if limits.lower > limits.upper {
                        return Err(urdf_err(
                            origin,
                            format!(
                                "{what}: <limit> expected lower <= upper, got {} > {}",
                                limits.lower, limits.upper
                            ),
                        ));
                    }
                    let body = joints.len() + 1;
                    joints.push(Joint {
                        name: j.name.clone(),
                        kind,
                        parent_body: pbody,
                        child_body: body,
                        placement,
                        axis: Unit::new_normalize(a),
                        coordinate,
                        limits,
                    });
                    (body, Isometry3::identity())
                }
                ref other => {
                    return Err(urdf_err(
                        origin,
                        format!(
                            "{what} has type {other:?}, which velcontact does not support inside the tree \
                             (supported: revolute, continuous, prismatic, fixed; for a free root use the floating-base option)"
                        ),
                    ));
                }
            };
            links[link_pos[child]] = Some(Link {
                name: child.to_string(),
                body,
                placement: link_placement,
                parent_joint: Some(j.name.clone()),
                collisions: Vec::new(),
                inertial: None,
            });
            stack.push(child);
        }
        // Visit the first child next: reverse the children just pushed.
        stack[depth_first_next..].reverse();
    }
    let mut out_links = Vec::with_capacity(links.len());
    for (i, l) in links.into_iter().enumerate() {
        let ul = &robot.links[i];
        let Some(mut l) = l else {
            return Err(urdf_err(
                origin,
                format!("link '{}' is not connected to the root '{root}'", ul.name),
            ));
        };
        l.collisions = ul
            .collision
            .iter()
            .map(|c| collision(c, origin, &ul.name))
            .collect::<Result<_>>()?;
        l.inertial = inertial(ul, origin)?;
        out_links.push(l);
    }
    let link_index = out_links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.clone(), i))
        .collect();
    let joint_index = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.clone(), i))
        .collect();
    let mut q_joints = vec![0; q_names.len()];
    for (i, j) in joints.iter().enumerate() {
        if let JointCoordinate::Independent { index } = j.coordinate {
            q_joints[index] = i;
        }
    }
    let mut body_inertia = vec![nalgebra::Matrix6::zeros(); joints.len() + 1];
    for l in &out_links {
        if let Some(i) = &l.inertial {
            body_inertia[l.body] += spatial_inertia(&(l.placement * i.origin), i.mass, &i.inertia);
        }
    }
    let inertias = body_inertia
        .iter()
        .map(crate::spatial::Inertia::from_matrix)
        .collect();
    Ok(Model {
        inertias,
        name: robot.name.clone(),
        floating_base: options.floating_base,
        joints,
        links: out_links,
        link_index,
        joint_index,
        fixed_joints,
        q_joints,
        q_names,
        resolver: MeshResolver {
            base_dir: options.base_dir.clone(),
            package_dirs: options.package_dirs.clone(),
        },
        loops: Vec::new(),
        passive: Vec::new(),
    })
}

/// The spatial inertia (`[v; w]` ordering) about the frame origin of a body
/// of mass `m` and inertia `ic` about its centre of mass, the centre-of-mass
/// frame at `com` in that frame.
pub(crate) fn spatial_inertia(
    com: &Isometry3<f64>,
    m: f64,
    ic: &Matrix3<f64>,
) -> nalgebra::Matrix6<f64> {
    let c = com.translation.vector;
    let r = com.rotation.to_rotation_matrix().into_inner();
    let io =
        r * ic * r.transpose() + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m;
    let ch = crate::spatial::hat(&c) * m;
    let mut out = nalgebra::Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * m));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-ch));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&ch);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&io);
    out
}
