//! Stage descriptions: URDF plus the `flexstage` extension elements.
//!
//! A parallel flexure stage has closed kinematic loops, but URDF describes a tree. The stage is
//! therefore written as a tree in which every loop is cut at one joint, and the cuts and the flexure
//! data live in namespaced extension elements, which `check_urdf` and `urdf-rs` skip. `urdf-rs` drops
//! unknown elements, so [`Stage::from_urdf_str`] parses the file twice: once with `urdf-rs` for the
//! standard part and once with `roxmltree` for the extensions.
//!
//! # Extension elements
//!
//! Namespace URI: [`FLEXSTAGE_NS`] (declare it on `<robot>`, e.g. `xmlns:flexstage="…"`).
//!
//! | element (parent) | attributes | meaning |
//! |---|---|---|
//! | `<flexstage:stage/>` (`robot`, exactly one) | `platform`, `tool` | the moving platform link, and the link whose frame is the tool frame |
//! | `<flexstage:loop_closure>` (`robot`) | `joint`, `link`; child `<origin xyz rpy/>` | the child frame of the cut joint `joint` is welded to `link` at `origin` (pose in the `link` frame) |
//! | `<flexstage:flexure/>` (`joint`, every movable joint) | `stiffness` (N/m prismatic, N·m/rad revolute), optional `damping` (N·s/m, N·m·s/rad; default 0) | the elastic restoring stiffness of the flexure about/along the joint |
//! | `<flexstage:actuator/>` (prismatic `joint`) | `rest_extension_m`, `max_acceleration_m_per_s2`, `k_v_per_m`, `b_v_s_per_m`, `m_v_s2_per_m`, `voltage_min_v`, `voltage_max_v` | the PEA drive of this axis; constants of the PEA model, eq. (8) of the seed paper |
//!
//! # What the loader uses and ignores
//!
//! Used: links (`inertial` mass, centre of mass and inertia), joints (`type`, `origin`, `parent`, `child`,
//! `axis`, `limit` lower/upper/effort/velocity, `dynamics` damping is ignored in favour of the
//! flexure element). Ignored: `visual`, `collision`, `material`, `mimic`, `calibration`,
//! `safety_controller`, `transmission`, `gazebo`, and any element of other namespaces.
//! Unknown elements *in the flexstage namespace* are an error (they are most likely typos).

mod error;
mod extensions;
mod planar;

pub use error::{StageError, StageFileError, TextPos};
pub use planar::{ActuatorParams, PlanarLeg, PlanarStage};

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::{HashMap, HashSet};

/// Namespace URI of the flexstage URDF extension elements.
pub const FLEXSTAGE_NS: &str = "https://example.invalid/flexstage/urdf/1";

/// The shipped 3-PRR stage (`models/stages/flexstage_3prr.urdf`), embedded so that it is available
/// from any working directory.
pub const FLEXSTAGE_3PRR_URDF: &str = include_str!("../../../models/stages/flexstage_3prr.urdf");

/// URDF joint type, as far as the stage solver distinguishes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` (a flexure hinge).
    Revolute,
    /// Translation along `axis` (a PEA-driven, flexure-guided slider).
    Prismatic,
    /// Rigid connection.
    Fixed,
    /// Any other URDF type (continuous, floating, planar, spherical); not supported by the solver.
    Other,
}

impl JointKind {
    fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
            JointKind::Other => "not revolute, prismatic or fixed",
        }
    }
}

/// Flexure stiffness of one joint, from `<flexstage:flexure>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flexure {
    /// Restoring stiffness: N/m for a prismatic joint, N·m/rad for a revolute joint.
    pub stiffness: f64,
    /// Viscous damping: N·s/m or N·m·s/rad. Default 0.
    pub damping: f64,
}

/// Mass properties of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkInfo {
    /// Link name.
    pub name: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Pose of the inertial frame in the link frame (m).
    pub inertial_origin: Isometry3<f64>,
    /// Inertia tensor about the centre of mass in the inertial frame, kg·m².
    pub inertia: Matrix3<f64>,
}

/// One URDF joint, with its flexstage extension data.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// Joint name.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Pose of the joint frame in the parent link frame (m, rad).
    pub origin: Isometry3<f64>,
    /// Joint axis in the joint frame (unit vector).
    pub axis: Vector3<f64>,
    /// Lower position limit (m or rad).
    pub lower: f64,
    /// Upper position limit (m or rad).
    pub upper: f64,
    /// Effort limit (N or N·m).
    pub effort: f64,
    /// Velocity limit (m/s or rad/s).
    pub velocity: f64,
    /// Flexure stiffness, if given.
    pub flexure: Option<Flexure>,
    /// PEA drive parameters, if this joint is an actuator.
    pub actuator: Option<ActuatorParams>,
}

/// A loop cut: the child frame of `joint` is rigidly attached to `link` at `origin`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopClosure {
    /// The cut joint (its child link is a massless stand-in for `link`).
    pub joint: String,
    /// The link the cut frame is welded to.
    pub link: String,
    /// Pose of the cut frame in the `link` frame.
    pub origin: Isometry3<f64>,
}

/// A stage description: URDF tree plus loop closures and flexure/actuator data.
///
/// This is the general, possibly non-planar, description; [`PlanarStage::new`] checks it against
/// what the planar 3-DOF solver needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// Robot name.
    pub name: String,
    /// Root link of the tree (the fixed base).
    pub base: String,
    /// The moving platform link.
    pub platform: String,
    /// The link whose frame is the tool frame (rigid on the platform).
    pub tool: String,
    /// All links.
    pub links: Vec<LinkInfo>,
    /// All joints.
    pub joints: Vec<JointInfo>,
    /// Loop closures.
    pub loop_closures: Vec<LoopClosure>,
}

/// Pose from URDF `xyz` / `rpy` (fixed-axis roll-pitch-yaw, R = Rz(yaw)·Ry(pitch)·Rx(roll)).
fn iso_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// A [`StageError`] and, when the fault sits in one element or attribute, where.
#[derive(Debug)]
struct Located {
    error: StageError,
    pos: Option<TextPos>,
}

impl From<StageError> for Located {
    fn from(error: StageError) -> Self {
        Self { error, pos: None }
    }
}

impl StageError {
    /// This error at element (or other node) `n`.
    fn at(self, n: &roxmltree::Node) -> Located {
        Located {
            error: self,
            pos: Some(pos_at(n.document(), n.range().start)),
        }
    }

    /// This error at attribute `name` of `n` if it is written there, else at `n`.
    fn at_attr(self, n: &roxmltree::Node, name: &str) -> Located {
        Located {
            error: self,
            pos: Some(attr_pos(n, name)),
        }
    }
}

/// The `<joint name="…">` element of `doc`.
fn joint_element<'a, 'i>(
    doc: &'a roxmltree::Document<'i>,
    name: &str,
) -> Option<roxmltree::Node<'a, 'i>> {
    doc.root_element()
        .children()
        .find(|c| c.has_tag_name("joint") && c.attribute("name") == Some(name))
}

/// Where `e` sits in `doc`, found from the joint it names: the joint's element, or for a loop
/// closure that does not close, its `<flexstage:loop_closure>` element.
fn locate(doc: &roxmltree::Document, e: &StageError) -> Option<TextPos> {
    let joint = e.joint()?;
    let loop_closure = matches!(e, StageError::LoopNotClosed { .. })
        .then(|| {
            doc.root_element().children().find(|c| {
                c.tag_name().namespace() == Some(FLEXSTAGE_NS)
                    && c.tag_name().name() == "loop_closure"
                    && c.attribute("joint") == Some(joint)
            })
        })
        .flatten();
    let node = loop_closure.or_else(|| joint_element(doc, joint))?;
    e.clone().at(&node).pos
}

/// Where attribute `attribute` of the `<flexstage:actuator>` of joint `joint` is written in the
/// URDF `text` (for messages about a drive constant, e.g. `m_v_s2_per_m`).
pub fn actuator_attribute_pos(text: &str, joint: &str, attribute: &str) -> Option<TextPos> {
    let doc = roxmltree::Document::parse(text).ok()?;
    let actuator = joint_element(&doc, joint)?.children().find(|c| {
        c.tag_name().namespace() == Some(FLEXSTAGE_NS) && c.tag_name().name() == "actuator"
    })?;
    Some(attr_pos(&actuator, attribute))
}

/// Line and column of byte offset `at` of `doc`'s text.
fn pos_at(doc: &roxmltree::Document, at: usize) -> TextPos {
    let p = doc.text_pos_at(at);
    TextPos {
        line: p.row,
        column: p.col,
    }
}

/// Where attribute `name` of `n` is written, or `n` itself when it has no such attribute.
fn attr_pos(n: &roxmltree::Node, name: &str) -> TextPos {
    let at = n
        .attribute_node(name)
        .map_or(n.range().start, |a| a.range().start);
    pos_at(n.document(), at)
}

impl Stage {
    /// Loads a stage from a file; the error names the file and, where it can, the line.
    pub fn from_urdf_file(path: &std::path::Path) -> Result<Self, StageFileError> {
        let (text, origin) = read_stage_file(path)?;
        Self::from_urdf_text(&text, &origin)
    }

    /// Parses URDF text; `origin` names it in the error, which also gives the line and column
    /// where the fault sits in one element or attribute.
    pub fn from_urdf_text(text: &str, origin: &str) -> Result<Self, StageFileError> {
        Self::parse(text).map_err(|l| StageFileError {
            origin: origin.into(),
            pos: l.pos,
            source: Box::new(l.error),
        })
    }

    /// The shipped 3-PRR stage ([`FLEXSTAGE_3PRR_URDF`]).
    pub fn shipped() -> Result<Self, StageError> {
        Self::from_urdf_str(FLEXSTAGE_3PRR_URDF)
    }

    /// Parses a stage from URDF text (two passes: `urdf-rs`, then `roxmltree` for the extensions).
    pub fn from_urdf_str(text: &str) -> Result<Self, StageError> {
        Self::parse(text).map_err(|l| l.error)
    }

    /// The two passes and the checks that tie them together: every link a joint, loop closure
    /// or the `<flexstage:stage>` element names exists, and the links form one tree.
    fn parse(text: &str) -> Result<Self, Located> {
        let doc = parse_xml(text)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| StageError::Urdf(e.to_string()))?;
        let ext = extensions::read(&doc)?;
        let places = JointPlaces { doc: &doc };
        let links: Vec<LinkInfo> = robot.links.iter().map(LinkInfo::from_urdf).collect();
        let link_names: HashSet<&str> = links.iter().map(|l| l.name.as_str()).collect();
        let joints = robot
            .joints
            .iter()
            .map(|j| JointInfo::from_urdf(j, &ext, &link_names, &places))
            .collect::<Result<Vec<_>, _>>()?;
        check_extension_joints(&ext, &joints, &places)?;
        let (platform, tool) = check_stage_links(&ext, &link_names)?;
        check_loop_closures(&ext, &joints, &link_names)?;
        let base = tree_root(&links, &joints, &places)?;
        let stage = Stage {
            name: robot.name.clone(),
            base,
            platform,
            tool,
            links,
            joints,
            loop_closures: ext.loops,
        };
        // Every link must be reachable from the root (rejects cycles among non-root links).
        stage.zero_configuration_poses()?;
        Ok(stage)
    }

    /// Looks up a joint by name.
    pub fn joint(&self, name: &str) -> Option<&JointInfo> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// Looks up a link by name.
    pub fn link(&self, name: &str) -> Option<&LinkInfo> {
        self.links.iter().find(|l| l.name == name)
    }

    /// World (base-frame) pose of every link at the zero joint configuration, m.
    pub fn zero_configuration_poses(&self) -> Result<HashMap<String, Isometry3<f64>>, StageError> {
        let mut poses = HashMap::new();
        poses.insert(self.base.clone(), Isometry3::identity());
        let mut frontier = vec![self.base.clone()];
        while let Some(parent) = frontier.pop() {
            let parent_pose = poses[&parent];
            for j in self.joints.iter().filter(|j| j.parent == parent) {
                if poses.contains_key(&j.child) {
                    return Err(StageError::Topology {
                        reason: format!("joint `{}` closes a cycle in the URDF tree", j.name),
                    });
                }
                poses.insert(j.child.clone(), parent_pose * j.origin);
                frontier.push(j.child.clone());
            }
        }
        if let Some(l) = self.links.iter().find(|l| !poses.contains_key(&l.name)) {
            return Err(StageError::Topology {
                reason: format!("link `{}` is not connected to the base", l.name),
            });
        }
        Ok(poses)
    }
}

/// The text of the stage file at `path` and the name errors give it (the path as written); a
/// file that cannot be read is a [`StageError::Read`] naming it.
fn read_stage_file(path: &std::path::Path) -> Result<(String, String), StageFileError> {
    let origin = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((text, origin)),
        Err(e) => Err(StageFileError {
            origin,
            pos: None,
            source: Box::new(StageError::Read(e.to_string())),
        }),
    }
}

/// The XML syntax pass: roxmltree says where the file breaks.
fn parse_xml(text: &str) -> Result<roxmltree::Document<'_>, Located> {
    roxmltree::Document::parse(text).map_err(|e| {
        let p = e.pos();
        Located {
            error: StageError::Xml(e.to_string()),
            pos: Some(TextPos {
                line: p.row,
                column: p.col,
            }),
        }
    })
}

/// Where a joint's elements are written in the URDF document, to place an error about it.
struct JointPlaces<'a, 'i> {
    doc: &'a roxmltree::Document<'i>,
}

impl JointPlaces<'_, '_> {
    /// `e` at the `<joint name="joint">` element, or without a position when there is none.
    fn joint(&self, e: StageError, joint: &str) -> Located {
        match joint_element(self.doc, joint) {
            Some(n) => e.at(&n),
            None => e.into(),
        }
    }

    /// `e` at attribute `attribute` of the joint's element, or without a position.
    fn joint_attribute(&self, e: StageError, joint: &str, attribute: &str) -> Located {
        match joint_element(self.doc, joint) {
            Some(n) => e.at_attr(&n, attribute),
            None => e.into(),
        }
    }

    /// `e` at attribute `attribute` of the joint's `<tag>` child (`<parent link>`, `<axis
    /// xyz>`), or at the joint when it has no such child.
    fn child_attribute(&self, e: StageError, joint: &str, tag: &str, attribute: &str) -> Located {
        let child =
            joint_element(self.doc, joint).and_then(|n| n.children().find(|c| c.has_tag_name(tag)));
        match child {
            Some(n) => e.at_attr(&n, attribute),
            None => self.joint(e, joint),
        }
    }
}

impl JointKind {
    fn from_urdf(t: &urdf_rs::JointType) -> Self {
        match t {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            _ => JointKind::Other,
        }
    }
}

impl LinkInfo {
    /// Mass properties of a URDF link; the inertia matrix is made symmetric from its six
    /// entries.
    fn from_urdf(l: &urdf_rs::Link) -> Self {
        let i = &l.inertial.inertia;
        LinkInfo {
            name: l.name.clone(),
            mass_kg: l.inertial.mass.value,
            inertial_origin: iso_from_xyz_rpy(l.inertial.origin.xyz.0, l.inertial.origin.rpy.0),
            inertia: Matrix3::new(
                i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
            ),
        }
    }
}

impl JointInfo {
    /// A URDF joint with its extension data, checked: its links exist, a movable joint has a
    /// non-zero axis (made unit) and a flexure, an actuator is prismatic.
    fn from_urdf(
        j: &urdf_rs::Joint,
        ext: &extensions::Extensions,
        links: &HashSet<&str>,
        places: &JointPlaces,
    ) -> Result<Self, Located> {
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                let e = StageError::UnknownLink {
                    referenced_by: format!("joint `{}` ({role})", j.name),
                    link: link.clone(),
                };
                return Err(places.child_attribute(e, &j.name, role, "link"));
            }
        }
        let kind = JointKind::from_urdf(&j.joint_type);
        let axis = unit_axis(j, kind, places)?;
        let je = ext.joints.get(j.name.as_str());
        let flexure = je.and_then(|e| e.flexure);
        let actuator = je.and_then(|e| e.actuator.clone());
        if actuator.is_some() && kind != JointKind::Prismatic {
            let e = StageError::ActuatorNotPrismatic {
                joint: j.name.clone(),
                joint_type: kind.name().into(),
            };
            return Err(places.joint_attribute(e, &j.name, "type"));
        }
        if matches!(kind, JointKind::Revolute | JointKind::Prismatic) && flexure.is_none() {
            let e = StageError::MissingStiffness {
                joint: j.name.clone(),
            };
            return Err(places.joint(e, &j.name));
        }
        Ok(JointInfo {
            name: j.name.clone(),
            kind,
            parent: j.parent.link.clone(),
            child: j.child.link.clone(),
            origin: iso_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0),
            axis,
            lower: j.limit.lower,
            upper: j.limit.upper,
            effort: j.limit.effort,
            velocity: j.limit.velocity,
            flexure,
            actuator,
        })
    }
}

/// The joint's axis made unit; a movable joint's axis must be a finite non-zero vector (a
/// fixed joint's is kept as written when it is zero).
fn unit_axis(
    j: &urdf_rs::Joint,
    kind: JointKind,
    places: &JointPlaces,
) -> Result<Vector3<f64>, Located> {
    let axis = Vector3::from(j.axis.xyz.0);
    let norm = axis.norm();
    if kind != JointKind::Fixed && !(norm.is_finite() && norm > 0.0) {
        let [x, y, z] = j.axis.xyz.0;
        let e = StageError::BadAttribute {
            element: format!("axis (joint `{}`)", j.name),
            attribute: "xyz".into(),
            value: format!("{x} {y} {z}"),
            reason: "axis must be a non-zero vector".into(),
        };
        return Err(places.child_attribute(e, &j.name, "axis", "xyz"));
    }
    Ok(if norm > 0.0 { axis / norm } else { axis })
}

/// Every joint an extension element sits in is a joint of the URDF tree.
fn check_extension_joints(
    ext: &extensions::Extensions,
    joints: &[JointInfo],
    places: &JointPlaces,
) -> Result<(), Located> {
    for name in ext.joints.keys() {
        if !joints.iter().any(|j| j.name == *name) {
            let e = StageError::UnknownJoint {
                referenced_by: "a flexstage extension element".into(),
                joint: (*name).to_string(),
            };
            return Err(places.joint(e, name));
        }
    }
    Ok(())
}

/// `(platform, tool)` of the `<flexstage:stage>` element, both links of the tree.
fn check_stage_links(
    ext: &extensions::Extensions,
    links: &HashSet<&str>,
) -> Result<(String, String), Located> {
    let (platform, tool) = ext.stage.clone();
    for (role, link) in [("platform", &platform), ("tool", &tool)] {
        if !links.contains(link.as_str()) {
            let e = StageError::UnknownLink {
                referenced_by: format!("<flexstage:stage {role}=…>"),
                link: link.clone(),
            };
            return Err(e.at_attr(&ext.stage_node, role));
        }
    }
    Ok((platform, tool))
}

/// Every loop closure cuts a joint of the tree and welds to a link of it.
fn check_loop_closures(
    ext: &extensions::Extensions,
    joints: &[JointInfo],
    links: &HashSet<&str>,
) -> Result<(), Located> {
    for (lc, n) in ext.loops.iter().zip(&ext.loop_nodes) {
        if !joints.iter().any(|j| j.name == lc.joint) {
            let e = StageError::UnknownJoint {
                referenced_by: "<flexstage:loop_closure>".into(),
                joint: lc.joint.clone(),
            };
            return Err(e.at_attr(n, "joint"));
        }
        if !links.contains(lc.link.as_str()) {
            let e = StageError::UnknownLink {
                referenced_by: format!("<flexstage:loop_closure joint=\"{}\">", lc.joint),
                link: lc.link.clone(),
            };
            return Err(e.at_attr(n, "link"));
        }
    }
    Ok(())
}

/// The root link of the tree (the base), after the tree check: exactly one root, every other
/// link the child of exactly one joint.
fn tree_root(
    links: &[LinkInfo],
    joints: &[JointInfo],
    places: &JointPlaces,
) -> Result<String, Located> {
    let mut parent_count: HashMap<&str, usize> = HashMap::new();
    for j in joints {
        *parent_count.entry(j.child.as_str()).or_default() += 1;
    }
    if let Some((link, _)) = parent_count.iter().find(|(_, n)| **n > 1) {
        let e = StageError::Topology {
            reason: format!("link `{link}` is the child of more than one joint"),
        };
        // At the second joint that claims it.
        return Err(match joints.iter().filter(|j| j.child == *link).nth(1) {
            Some(j) => places.joint(e, &j.name),
            None => e.into(),
        });
    }
    let roots: Vec<&str> = links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_count.contains_key(n))
        .collect();
    match roots.as_slice() {
        [one] => Ok((*one).to_string()),
        _ => Err(StageError::Topology {
            reason: format!("expected one root link, found {roots:?}"),
        }
        .into()),
    }
}
