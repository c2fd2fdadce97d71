//! Stage loading: the shipped stage loads, and each kind of broken file gives its typed error.
//!
//! Broken files are made from the shipped URDF by one textual edit each, so every test
//! exercises exactly one fault.

use manipulator::stage::{FLEXSTAGE_3PRR_URDF, JointKind, PlanarStage, Stage, StageError};

fn edited(from: &str, to: &str) -> String {
    assert!(
        FLEXSTAGE_3PRR_URDF.contains(from),
        "fixture edit `{from}` not found"
    );
    FLEXSTAGE_3PRR_URDF.replacen(from, to, 1)
}

#[test]
fn shipped_stage_loads_with_all_extension_data() {
    let stage = Stage::shipped().expect("shipped stage");
    assert_eq!(stage.base, "base_link");
    assert_eq!(stage.platform, "platform");
    assert_eq!(stage.loop_closures.len(), 2);
    let act = stage.joint("act_2").expect("act_2");
    assert_eq!(act.kind, JointKind::Prismatic);
    let drive = act.actuator.as_ref().expect("drive");
    assert!((drive.k_v_per_m - 5e5).abs() < 1e-9);
    let hinge = stage.joint("hinge_b3").expect("hinge_b3");
    let k = hinge.flexure.expect("flexure").stiffness;
    assert!((k - 8.96565).abs() < 1e-4, "{k}");

    let planar = PlanarStage::new(stage).expect("planar");
    assert_eq!(planar.axis_names(), ["act_1", "act_2", "act_3"]);
    for leg in &planar.legs {
        assert!((leg.length_m - 0.02).abs() < 1e-12);
        assert!((leg.b.norm() - 0.015).abs() < 1e-12);
    }
}

#[test]
fn urdf_rs_alone_accepts_the_shipped_file() {
    let robot = urdf_rs::read_from_string(FLEXSTAGE_3PRR_URDF).expect("urdf-rs");
    assert_eq!(robot.joints.len(), 10);
}

#[test]
fn unknown_link() {
    let text = edited(
        "<parent link=\"slider_2\"/>",
        "<parent link=\"slider_two\"/>",
    );
    match Stage::from_urdf_str(&text) {
        Err(StageError::UnknownLink { link, .. }) => assert_eq!(link, "slider_two"),
        other => panic!("expected UnknownLink, got {other:?}"),
    }
}

#[test]
fn loop_cut_naming_a_missing_joint() {
    let text = edited(
        "<flexstage:loop_closure joint=\"hinge_b3\"",
        "<flexstage:loop_closure joint=\"hinge_b9\"",
    );
    match Stage::from_urdf_str(&text) {
        Err(StageError::UnknownJoint {
            joint,
            referenced_by,
        }) => {
            assert_eq!(joint, "hinge_b9");
            assert!(referenced_by.contains("loop_closure"));
        }
        other => panic!("expected UnknownJoint, got {other:?}"),
    }
}

#[test]
fn loop_closure_naming_a_missing_link() {
    let text = edited(
        "joint=\"hinge_b2\" link=\"platform\"",
        "joint=\"hinge_b2\" link=\"platfrom\"",
    );
    assert!(matches!(
        Stage::from_urdf_str(&text),
        Err(StageError::UnknownLink { link, .. }) if link == "platfrom"
    ));
}

#[test]
fn missing_stiffness() {
    // Drop the flexure element of hinge_a2 (the second hinge_a flexure in the file).
    let marker = "<joint name=\"hinge_a2\" type=\"revolute\">";
    let start = FLEXSTAGE_3PRR_URDF.find(marker).expect("hinge_a2");
    let rel = FLEXSTAGE_3PRR_URDF[start..]
        .find("<flexstage:flexure")
        .expect("flexure");
    let end = FLEXSTAGE_3PRR_URDF[start + rel..].find("/>").expect("end") + start + rel + 2;
    let text = format!(
        "{}{}",
        &FLEXSTAGE_3PRR_URDF[..start + rel],
        &FLEXSTAGE_3PRR_URDF[end..]
    );
    match Stage::from_urdf_str(&text) {
        Err(StageError::MissingStiffness { joint }) => assert_eq!(joint, "hinge_a2"),
        other => panic!("expected MissingStiffness, got {other:?}"),
    }
}

#[test]
fn actuator_not_prismatic() {
    let text = edited(
        "<joint name=\"act_3\" type=\"prismatic\">",
        "<joint name=\"act_3\" type=\"revolute\">",
    );
    match Stage::from_urdf_str(&text) {
        Err(StageError::ActuatorNotPrismatic { joint, joint_type }) => {
            assert_eq!(joint, "act_3");
            assert_eq!(joint_type, "revolute");
        }
        other => panic!("expected ActuatorNotPrismatic, got {other:?}"),
    }
}

#[test]
fn not_planar_when_the_planar_solver_needs_it() {
    // Tilt hinge A of leg 1 about x: a valid URDF, and a valid general Stage, but not planar.
    let marker = "<joint name=\"hinge_a1\" type=\"revolute\">";
    let start = FLEXSTAGE_3PRR_URDF.find(marker).expect("hinge_a1");
    let text = format!(
        "{}{}",
        &FLEXSTAGE_3PRR_URDF[..start],
        FLEXSTAGE_3PRR_URDF[start..].replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 1 1\"/>", 1)
    );
    let stage = Stage::from_urdf_str(&text).expect("general stage still loads");
    match PlanarStage::new(stage) {
        Err(StageError::NotPlanar { joint, .. }) => assert_eq!(joint, "hinge_a1"),
        other => panic!("expected NotPlanar, got {other:?}"),
    }
}

#[test]
fn loop_that_does_not_close() {
    let text = edited(
        "<origin xyz=\"-0.0129903810567666 -0.0225 0\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"-0.0129903810567666 -0.0226 0\" rpy=\"0 0 0\"/>",
    );
    match PlanarStage::from_urdf_str(&text) {
        Err(StageError::LoopNotClosed { joint, gap_m, .. }) => {
            assert_eq!(joint, "hinge_b2");
            assert!((gap_m - 1e-4).abs() < 1e-9, "{gap_m}");
        }
        other => panic!("expected LoopNotClosed, got {other:?}"),
    }
}

#[test]
fn bad_and_unknown_extension_attributes() {
    let text = edited("stiffness=\"106222\"", "stiffness=\"stiff\"");
    assert!(matches!(
        Stage::from_urdf_str(&text),
        Err(StageError::BadAttribute { attribute, .. }) if attribute == "stiffness"
    ));
    let text = edited("<flexstage:stage ", "<flexstage:stgae ");
    assert!(matches!(
        Stage::from_urdf_str(&text),
        Err(StageError::UnknownExtension { element }) if element == "stgae"
    ));
    let text = edited(" k_v_per_m=\"5.0e5\"", "");
    assert!(matches!(
        Stage::from_urdf_str(&text),
        Err(StageError::MissingAttribute { attribute, .. }) if attribute == "k_v_per_m"
    ));
}

#[test]
fn malformed_xml_is_a_parse_error_not_a_panic() {
    let text = &FLEXSTAGE_3PRR_URDF[..FLEXSTAGE_3PRR_URDF.len() / 2];
    assert!(matches!(
        Stage::from_urdf_str(text),
        Err(StageError::Urdf(_) | StageError::Xml(_))
    ));
}

/// Line (1-based) of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> u32 {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle in the fixture") as u32
        + 1
}

#[test]
fn file_errors_name_the_file_line_and_column() {
    use manipulator::stage::StageFileError;

    // An extension attribute: the position of the attribute itself.
    let text = edited("k_v_per_m=\"5.0e5\"", "k_v_per_m=\"-5.0e5\"");
    let e: StageFileError = PlanarStage::from_urdf_text(&text, "s.urdf").unwrap_err();
    let pos = e.pos.expect("position");
    assert_eq!(pos.line, line_of(&text, "k_v_per_m=\"-5.0e5\""));
    let col = text
        .lines()
        .nth(pos.line as usize - 1)
        .unwrap()
        .find("k_v_per_m")
        .unwrap()
        + 1;
    assert_eq!(pos.column as usize, col);
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!(
            "s.urdf:{}:{col}: <flexstage:actuator (joint `act_1`)>",
            pos.line
        )) && msg.contains("`k_v_per_m` = `-5.0e5`: must be > 0"),
        "{msg}"
    );

    // A planar check after parsing: the element of the joint it names.
    let marker = "<joint name=\"hinge_a1\" type=\"revolute\">";
    let start = FLEXSTAGE_3PRR_URDF.find(marker).expect("hinge_a1");
    let text = format!(
        "{}{}",
        &FLEXSTAGE_3PRR_URDF[..start],
        FLEXSTAGE_3PRR_URDF[start..].replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 1 1\"/>", 1)
    );
    let e = PlanarStage::from_urdf_text(&text, "s.urdf").unwrap_err();
    assert!(matches!(*e.source, StageError::NotPlanar { .. }), "{e}");
    assert_eq!(e.pos.map(|p| p.line), Some(line_of(&text, marker)));
    assert!(
        e.to_string()
            .contains("revolute axis (0, -0.707107, 0.707107) is not along z"),
        "{e}"
    );

    // Broken XML: roxmltree's position.
    let text = FLEXSTAGE_3PRR_URDF.replacen("<joint name=\"act_2\"", "<joint name=\"act_2\"<", 1);
    let e = PlanarStage::from_urdf_text(&text, "s.urdf").unwrap_err();
    assert!(matches!(*e.source, StageError::Xml(_)), "{e}");
    assert_eq!(
        e.pos.map(|p| p.line),
        Some(line_of(&text, "<joint name=\"act_2\"<"))
    );

    // A file that is not there.
    let e = PlanarStage::from_urdf_file(std::path::Path::new("/nonexistent/s.urdf")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/s.urdf: cannot read the file"),
        "{e}"
    );
}
