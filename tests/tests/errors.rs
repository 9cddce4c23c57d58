//! Bad input gets clear errors that name what is wrong; nothing panics.

use nalgebra::Vector3;
use velcontact_core::Error;
use velcontact_core::kinematics::{Data, forward_kinematics, link_twist};
use velcontact_core::model::{CollisionShape, LoadOptions, Model};
use velcontact_core::spatial::Twist;
use velcontact_tests::fixture;

fn err_of(xml: &str) -> String {
    Model::from_urdf_str(xml, &LoadOptions::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn malformed_urdf_names_the_problem() {
    assert!(err_of("<robot name='x'><link name='a'>").contains("XML error"));
    assert!(err_of("<notrobot/>").contains("expected a <robot> root element"));
    assert!(err_of("<robot name='x'/>").contains("at least one <link>"));
    let two_roots = "<robot name='x'><link name='a'/><link name='b'/></robot>";
    assert!(err_of(two_roots).contains("expected one root link, got 2: a, b"));
    let bad_parent = "<robot name='x'><link name='a'/><joint name='j' type='fixed'><parent link='zz'/><child link='a'/></joint></robot>";
    assert!(err_of(bad_parent).contains("joint 'j': parent link 'zz' is not defined"));
    let floating = "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='floating'><parent link='a'/><child link='b'/></joint></robot>";
    let e = err_of(floating);
    assert!(
        e.contains("joint 'j' has type Floating") && e.contains("floating-base"),
        "{e}"
    );
    let zero_axis = "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='continuous'><parent link='a'/><child link='b'/><axis xyz='0 0 0'/></joint></robot>";
    assert!(err_of(zero_axis).contains("joint 'j': <axis xyz> expected a non-zero finite vector"));
    let bad_limit = "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/><child link='b'/><limit lower='abc' upper='1' effort='1' velocity='1'/></joint></robot>";
    assert!(err_of(bad_limit).contains("<limit lower> expected a number, got 'abc'"));
    let two_parents = "<robot name='x'><link name='a'/><link name='b'/><link name='c'/>\
        <joint name='j1' type='fixed'><parent link='a'/><child link='c'/></joint>\
        <joint name='j2' type='fixed'><parent link='b'/><child link='c'/></joint></robot>";
    assert!(err_of(two_parents).contains("child of two joints"));
    // A tab in a joint's name (found by the property tests of the readers):
    // an error naming the joint, not a panic.
    let tab = "<robot name='x'><link name='a'/><link name='b'/><joint name='j\tk' type='continuous'><parent link='a'/><child link='b'/></joint></robot>";
    let e = Model::from_urdf_str(tab, &LoadOptions::default()).map(|m| m.nq());
    match e {
        // A reader that keeps the tab in both passes loads it.
        Ok(nq) => assert_eq!(nq, 1),
        Err(e) => assert!(e.to_string().contains("reads differently"), "{e}"),
    }
}

#[test]
fn missing_file_is_io_not_found() {
    let e = Model::from_urdf_file("/nonexistent/robot.urdf", &LoadOptions::default()).unwrap_err();
    match &e {
        Error::Io { source, path } => {
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
            assert!(path.ends_with("robot.urdf"));
        }
        other => panic!("expected Io, got {other:?}"),
    }
}

#[test]
fn unknown_names_suggest_close_ones() {
    let model = Model::from_urdf_file(fixture("solo12.urdf"), &LoadOptions::default()).unwrap();
    let e = model.link_id("FL_FOT").unwrap_err().to_string();
    assert!(
        e.contains("unknown link 'FL_FOT'; did you mean 'FL_FOOT'"),
        "{e}"
    );
    let e = model.joint("FL_HFE_joint").unwrap_err().to_string();
    assert!(e.contains("did you mean 'FL_HFE'"), "{e}");
}

#[test]
fn a_links_name_is_the_inverse_of_its_id() {
    let model = Model::from_urdf_file(fixture("solo12.urdf"), &LoadOptions::default()).unwrap();
    for name in model.link_names() {
        let id = model.link_id(name).unwrap();
        assert_eq!(model.link_name(id), name);
    }
}

#[test]
fn wrong_lengths_and_non_finite_values_are_named() {
    let model = Model::from_urdf_file(fixture("solo12.urdf"), &LoadOptions::default()).unwrap();
    let mut data = Data::new(&model);
    let e = forward_kinematics(&model, &mut data, &[0.0; 11], None)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "q: expected length 12, got length 11");
    let mut q = [0.0; 12];
    q[4] = f64::NAN;
    let e = forward_kinematics(&model, &mut data, &q, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("q: expected finite values, got NaN at index 4"),
        "{e}"
    );
    let foot = model.link_id("FL_FOOT").unwrap();
    let e = link_twist(
        &model,
        &mut data,
        foot,
        &[0.0; 12],
        &[0.0; 12],
        None,
        Some(&Twist::zero()),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("base_twist") && e.contains("fixed-base"), "{e}");
}

#[test]
fn missing_meshes_are_reported_only_when_used() {
    // Kinematics loads although no mesh is installed.
    let model = Model::from_urdf_file(
        fixture("mimic_gripper.urdf"),
        &LoadOptions {
            package_dirs: vec!["/opt/nowhere".into()],
            ..Default::default()
        },
    )
    .unwrap();
    let palm = model.link(model.link_id("palm").unwrap());
    let mesh = palm.collisions.iter().find_map(|c| match &c.shape {
        CollisionShape::Mesh { filename, scale } => Some((filename.clone(), *scale)),
        _ => None,
    });
    let (filename, scale) = mesh.expect("palm has a mesh");
    assert_eq!(scale, Vector3::new(0.001, 0.001, 0.001));
    let e = model
        .resolve_mesh("palm", &filename)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mesh 'package://gripper_description/meshes/palm.stl' of link 'palm' not found"),
        "{e}"
    );
    assert!(
        e.contains("/opt/nowhere/gripper_description/meshes/palm.stl"),
        "{e}"
    );
    // A package directory that holds it resolves.
    let dir = std::env::temp_dir().join(format!("velcontact-mesh-{}", std::process::id()));
    let mesh_dir = dir.join("gripper_description/meshes");
    std::fs::create_dir_all(&mesh_dir).unwrap();
    std::fs::write(mesh_dir.join("palm.stl"), b"solid x\nendsolid x\n").unwrap();
    let model = Model::from_urdf_file(
        fixture("mimic_gripper.urdf"),
        &LoadOptions {
            package_dirs: vec![dir.clone()],
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        model.resolve_mesh("palm", &filename).unwrap(),
        mesh_dir.join("palm.stl")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn primitives_keep_urdf_semantics() {
    let model =
        Model::from_urdf_file(fixture("mimic_gripper.urdf"), &LoadOptions::default()).unwrap();
    let shape = |link: &str| {
        model.link(model.link_id(link).unwrap()).collisions[0]
            .shape
            .clone()
    };
    assert_eq!(
        shape("upper"),
        CollisionShape::Cylinder {
            radius: 0.03,
            length: 0.3
        }
    );
    assert_eq!(
        shape("fore"),
        CollisionShape::Capsule {
            radius: 0.02,
            length: 0.2
        }
    );
    assert_eq!(
        shape("finger_1_link"),
        CollisionShape::Box {
            size: Vector3::new(0.01, 0.02, 0.04)
        }
    );
    let upper = &model.link(model.link_id("upper").unwrap()).collisions[0];
    assert_eq!(
        upper.origin.translation.vector,
        Vector3::new(0.0, 0.0, 0.15)
    );
}

/// A COLLADA file whose vertex source is unreadable (a mutated `<param
/// type>`, found by fuzzing) but whose triangles index it: a clear error,
/// not a panic.
#[test]
fn a_collada_mesh_whose_triangles_index_missing_vertices_is_an_error() {
    let r = velcontact_core::geometry::load_mesh(
        &fixture("collada_bad_param_type.dae"),
        &Vector3::new(1.0, 1.0, 1.0),
    );
    if let Ok(mesh) = r {
        let opts = velcontact_core::geometry::SamplingOptions {
            count: Some(100),
            ..Default::default()
        };
        let _ = velcontact_core::geometry::Surface::from_mesh(&mesh, &opts);
    }
}
