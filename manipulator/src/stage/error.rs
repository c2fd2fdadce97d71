//! Typed errors of stage loading.

use axis_control::Num;
use thiserror::Error;

/// Why a stage description could not be loaded.
///
/// Every variant names the element, joint or link at fault, so a user can find it in the file;
/// [`StageFileError`] adds the file and the line.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum StageError {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Read(String),
    /// `urdf-rs` rejected the file (malformed XML or a missing mandatory URDF element).
    #[error("URDF parse error: {0}")]
    Urdf(String),
    /// The second XML pass (for the `flexstage:` extension elements) failed to parse the file.
    #[error("XML parse error: {0}")]
    Xml(String),
    /// A joint, loop closure or the `flexstage:stage` element names a link that does not exist.
    #[error("{referenced_by} names unknown link `{link}`")]
    UnknownLink {
        /// What referenced the link (for example "joint `act_1` (parent)").
        referenced_by: String,
        /// The link name that was not found.
        link: String,
    },
    /// A loop closure names a joint that does not exist.
    #[error("{referenced_by} names unknown joint `{joint}`")]
    UnknownJoint {
        /// What referenced the joint.
        referenced_by: String,
        /// The joint name that was not found.
        joint: String,
    },
    /// A movable joint (every one is a flexure) has no `<flexstage:flexure stiffness="…"/>`.
    #[error("joint `{joint}` has no <flexstage:flexure stiffness=\"…\"/> element")]
    MissingStiffness {
        /// The joint without stiffness.
        joint: String,
    },
    /// A joint carrying `<flexstage:actuator>` is not prismatic.
    #[error("actuator joint `{joint}` is {joint_type}, but a PEA drive must be a prismatic joint")]
    ActuatorNotPrismatic {
        /// The actuator joint.
        joint: String,
        /// Its URDF type.
        joint_type: String,
    },
    /// The planar solver needs every joint frame rotated about z only, revolute axes along z and
    /// prismatic axes in the x-y plane.
    #[error("stage is not planar at joint `{joint}`: {reason}")]
    NotPlanar {
        /// The offending joint (or loop closure).
        joint: String,
        /// What is out of plane.
        reason: String,
    },
    /// A mandatory attribute of a `flexstage:` element is missing.
    #[error("<{element}> is missing attribute `{attribute}`")]
    MissingAttribute {
        /// Element (with the joint it sits in, if any).
        element: String,
        /// Attribute name.
        attribute: String,
    },
    /// An attribute value is not a number, or is out of its physical range.
    #[error("<{element}> attribute `{attribute}` = `{value}`: {reason}")]
    BadAttribute {
        /// Element (with the joint it sits in, if any).
        element: String,
        /// Attribute name.
        attribute: String,
        /// The raw value.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An element in the `flexstage` namespace that this loader does not know (probably a typo).
    #[error("unknown extension element <flexstage:{element}>")]
    UnknownExtension {
        /// Local name of the element.
        element: String,
    },
    /// `<flexstage:stage platform="…" tool="…"/>` is missing or duplicated.
    #[error(
        "expected exactly one <flexstage:stage platform=\"…\" tool=\"…\"/> inside <robot>, found {found}"
    )]
    StageElement {
        /// How many were found.
        found: usize,
    },
    /// The link/joint graph is not the tree-of-legs the solver expects.
    #[error("stage topology: {reason}")]
    Topology {
        /// Description of the problem.
        reason: String,
    },
    /// The planar 3-DOF solver needs exactly three actuators.
    #[error("a planar 3-DOF stage needs exactly 3 actuators, found {found}")]
    ActuatorCount {
        /// Number of `<flexstage:actuator>` joints found.
        found: usize,
    },
    /// At the zero configuration the cut frame of a loop closure does not meet its link frame.
    #[error(
        "loop closure at joint `{joint}` does not close at the zero configuration: gap {} m, {} rad \
         (at most 1e-9 m and 1e-9 rad)",
        Num::new(*gap_m),
        Num::new(*angle_rad)
    )]
    LoopNotClosed {
        /// The cut joint.
        joint: String,
        /// Translational gap, m.
        gap_m: f64,
        /// Rotational gap, rad.
        angle_rad: f64,
    },
    /// A leg's link is perpendicular to its actuation axis at home, so the actuator has no
    /// authority over it (a singular configuration).
    #[error("leg of actuator `{joint}` is singular at home (link perpendicular to the drive axis)")]
    SingularLeg {
        /// The actuator joint of the leg.
        joint: String,
    },
}

impl StageError {
    /// The joint the error is about, when it names one (directly, or as the joint an element
    /// sits in: "flexstage:actuator (joint `act_1`)").
    pub fn joint(&self) -> Option<&str> {
        match self {
            Self::MissingStiffness { joint }
            | Self::ActuatorNotPrismatic { joint, .. }
            | Self::NotPlanar { joint, .. }
            | Self::LoopNotClosed { joint, .. }
            | Self::SingularLeg { joint } => Some(joint),
            Self::BadAttribute { element, .. } | Self::MissingAttribute { element, .. } => element
                .split_once("(joint `")
                .and_then(|(_, rest)| rest.split_once('`'))
                .map(|(name, _)| name),
            _ => None,
        }
    }
}

/// Line and column (1-based) of a place in a stage file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextPos {
    /// Line, 1-based.
    pub line: u32,
    /// Column, 1-based.
    pub column: u32,
}

/// A stage description that could not be loaded: which file, where in it (when the fault sits
/// in one element or attribute), and why. Displays as `FILE:LINE:COLUMN: message`.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{origin}{}: {source}", At(*pos))]
pub struct StageFileError {
    /// The file's path, or the name of an embedded description.
    pub origin: String,
    /// Where in the file, when known.
    pub pos: Option<TextPos>,
    /// What is wrong.
    pub source: Box<StageError>,
}

struct At(Option<TextPos>);

impl std::fmt::Display for At {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(p) => write!(f, ":{}:{}", p.line, p.column),
            None => Ok(()),
        }
    }
}
