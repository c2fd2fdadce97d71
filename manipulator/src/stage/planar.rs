//! The planar 3-DOF view of a stage: three P-R-R legs between the base and the platform.

use super::{JointInfo, JointKind, Stage, StageError, StageFileError, locate, read_stage_file};
use axis_control::Num;
use nalgebra::{Isometry3, Vector2, Vector3};
use std::collections::HashMap;

/// Tolerance for "in plane" checks on unit vectors (dimensionless).
const PLANAR_TOL: f64 = 1e-9;
/// Largest accepted loop-closure gap at the zero configuration, m.
const LOOP_GAP_TOL_M: f64 = 1e-9;

/// PEA drive constants of one axis (from `<flexstage:actuator>`).
///
/// The voltage estimate is the PEA model of the seed paper, eq. (8), without hysteresis:
/// `v ≈ m·ẍ + b·ẋ + k·x` with `x = rest_extension_m + q` the PEA extension from its 0 V length.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorParams {
    /// PEA extension at joint position q = 0 (the stage's home), m.
    pub rest_extension_m: f64,
    /// Largest allowed actuator acceleration, m/s².
    pub max_acceleration_m_per_s2: f64,
    /// Stiffness constant k of eq. (8), V/m.
    pub k_v_per_m: f64,
    /// Damping constant b of eq. (8), V·s/m.
    pub b_v_s_per_m: f64,
    /// Mass constant m of eq. (8), V·s²/m.
    pub m_v_s2_per_m: f64,
    /// Lowest amplifier output, V.
    pub voltage_min_v: f64,
    /// Highest amplifier output, V.
    pub voltage_max_v: f64,
}

impl ActuatorParams {
    /// Estimated drive voltage for joint position `q_m`, velocity `qd` and acceleration `qdd`, V:
    /// `k·(x₀ + q) + b·q̇ + m·q̈` (eq. (8) without hysteresis or external force).
    pub fn voltage_estimate_v(&self, q_m: f64, qd_m_per_s: f64, qdd_m_per_s2: f64) -> f64 {
        self.k_v_per_m * (self.rest_extension_m + q_m)
            + self.b_v_s_per_m * qd_m_per_s
            + self.m_v_s2_per_m * qdd_m_per_s2
    }
}

/// One leg in the plane of the tool's home frame (all vectors in m, in that frame).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarLeg {
    /// Actuator (prismatic) joint name; also the axis name.
    pub actuator: String,
    /// Hinge on the slider.
    pub hinge_a: String,
    /// Hinge on the platform (a tree joint or a loop cut).
    pub hinge_b: String,
    /// Position of hinge A at q = 0, m.
    pub a0: Vector2<f64>,
    /// Unit drive direction of the slider.
    pub u: Vector2<f64>,
    /// Position of hinge B in the tool frame, m.
    pub b: Vector2<f64>,
    /// Hinge-to-hinge link length, m.
    pub length_m: f64,
    /// Stroke limits of the actuator joint, m.
    pub stroke_m: (f64, f64),
    /// Velocity limit of the actuator joint, m/s.
    pub velocity_limit_m_per_s: f64,
    /// Hinge A and hinge B rotation limits, rad, as ((lo, hi), (lo, hi)), measured positive about +z.
    pub hinge_limits_rad: [(f64, f64); 2],
    /// Drive constants.
    pub drive: ActuatorParams,
}

/// A stage checked against the planar 3-PRR solver's needs, with its legs extracted.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarStage {
    /// The full description it came from.
    pub stage: Stage,
    /// The three legs, in actuator order of the URDF file.
    pub legs: [PlanarLeg; 3],
    /// Tool home pose in the base frame.
    pub tool_home: Isometry3<f64>,
}

/// A unit vector as `(x, y, z)` with six significant digits, round-off below 1e-12 shown as 0.
struct Xyz<'a>(&'a Vector3<f64>);

impl std::fmt::Display for Xyz<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = |v: f64| Num::new(if v.abs() < 1e-12 { 0.0 } else { v });
        write!(f, "({}, {}, {})", c(self.0.x), c(self.0.y), c(self.0.z))
    }
}

fn yaw_only(iso: &Isometry3<f64>) -> bool {
    (iso.rotation * Vector3::z() - Vector3::z()).norm() < PLANAR_TOL
}

fn to_plane(home: &Isometry3<f64>, p: &Vector3<f64>) -> Vector2<f64> {
    let local = home.inverse_transform_point(&nalgebra::Point3::from(*p));
    Vector2::new(local.x, local.y)
}

/// Sign convention: hinge angles are reported about +z; a joint whose axis is −z flips them.
fn z_limits(j: &JointInfo) -> (f64, f64) {
    if j.axis.z >= 0.0 {
        (j.lower, j.upper)
    } else {
        (-j.upper, -j.lower)
    }
}

impl PlanarStage {
    /// Loads and checks the shipped stage.
    pub fn shipped() -> Result<Self, StageError> {
        Self::new(Stage::shipped()?)
    }

    /// Parses URDF text and checks it for the planar solver.
    pub fn from_urdf_str(text: &str) -> Result<Self, StageError> {
        Self::new(Stage::from_urdf_str(text)?)
    }

    /// Parses URDF text and checks it for the planar solver; `origin` names the text in the
    /// error, which also gives the line and column of the element at fault where there is one
    /// (for the planar checks, the element of the joint they name).
    pub fn from_urdf_text(text: &str, origin: &str) -> Result<Self, StageFileError> {
        let stage = Stage::from_urdf_text(text, origin)?;
        Self::new(stage).map_err(|source| StageFileError {
            origin: origin.into(),
            pos: roxmltree::Document::parse(text)
                .ok()
                .and_then(|doc| locate(&doc, &source)),
            source: Box::new(source),
        })
    }

    /// Reads a stage file and checks it for the planar solver; errors as
    /// [`PlanarStage::from_urdf_text`].
    pub fn from_urdf_file(path: &std::path::Path) -> Result<Self, StageFileError> {
        let (text, origin) = read_stage_file(path)?;
        Self::from_urdf_text(&text, &origin)
    }

    /// Checks a stage for the planar 3-PRR solver and extracts its legs.
    ///
    /// Fails with [`StageError::NotPlanar`] if a joint frame is rotated out of the x-y plane, a
    /// revolute axis is not along z or a prismatic axis is not in the plane; with
    /// [`StageError::ActuatorCount`] unless there are three actuators; with
    /// [`StageError::Topology`] unless each actuator starts a base → slider → hinge A → link →
    /// hinge B chain that ends on the platform or on a loop cut; and with
    /// [`StageError::LoopNotClosed`] if a loop closure does not close at the zero configuration.
    pub fn new(stage: Stage) -> Result<Self, StageError> {
        let poses = HomePoses(stage.zero_configuration_poses()?);
        check_planar(&stage, &poses)?;
        let actuators: Vec<&JointInfo> = stage
            .joints
            .iter()
            .filter(|j| j.actuator.is_some())
            .collect();
        if actuators.len() != 3 {
            return Err(StageError::ActuatorCount {
                found: actuators.len(),
            });
        }
        let tool_home = poses.of(&stage.tool)?;
        let platform_pose = poses.of(&stage.platform)?;
        check_tool_rigid(&stage)?;
        let finder = LegFinder {
            stage: &stage,
            poses: &poses,
            tool_home,
            platform_pose,
        };
        let legs = actuators
            .into_iter()
            .map(|act| finder.leg(act))
            .collect::<Result<Vec<_>, _>>()?;
        let legs: [PlanarLeg; 3] = legs
            .try_into()
            .map_err(|_| StageError::ActuatorCount { found: 0 })?;
        Ok(PlanarStage {
            stage,
            legs,
            tool_home,
        })
    }

    /// Actuator (axis) names, in leg order.
    pub fn axis_names(&self) -> [&str; 3] {
        [
            self.legs[0].actuator.as_str(),
            self.legs[1].actuator.as_str(),
            self.legs[2].actuator.as_str(),
        ]
    }
}

/// World (base-frame) pose of every link at the zero configuration, m.
struct HomePoses(HashMap<String, Isometry3<f64>>);

impl HomePoses {
    /// The pose of `link`.
    fn of(&self, link: &str) -> Result<Isometry3<f64>, StageError> {
        self.0
            .get(link)
            .copied()
            .ok_or_else(|| StageError::Topology {
                reason: format!("link `{link}` has no pose"),
            })
    }

    /// The pose of joint `j`'s frame.
    fn joint_frame(&self, j: &JointInfo) -> Result<Isometry3<f64>, StageError> {
        Ok(self.of(&j.parent)? * j.origin)
    }

    /// Joint `j`'s axis in the base frame (unit).
    fn world_axis(&self, j: &JointInfo) -> Result<Vector3<f64>, StageError> {
        Ok(self.of(&j.parent)?.rotation * (j.origin.rotation * j.axis))
    }
}

/// Every joint frame and loop-closure origin turns about z only, revolute axes lie along z,
/// prismatic axes in the x-y plane, and no joint is of another type.
fn check_planar(stage: &Stage, poses: &HomePoses) -> Result<(), StageError> {
    for j in &stage.joints {
        if !yaw_only(&j.origin) {
            return Err(StageError::NotPlanar {
                joint: j.name.clone(),
                reason: "origin rotates the z axis (rpy roll/pitch not zero)".into(),
            });
        }
        let world_axis = poses.world_axis(j)?;
        match j.kind {
            JointKind::Revolute if (world_axis.z.abs() - 1.0).abs() > PLANAR_TOL => {
                return Err(StageError::NotPlanar {
                    joint: j.name.clone(),
                    reason: format!("revolute axis {} is not along z", Xyz(&world_axis)),
                });
            }
            JointKind::Prismatic if world_axis.z.abs() > PLANAR_TOL => {
                return Err(StageError::NotPlanar {
                    joint: j.name.clone(),
                    reason: format!("prismatic axis {} leaves the x-y plane", Xyz(&world_axis)),
                });
            }
            JointKind::Other => {
                return Err(StageError::Topology {
                    reason: format!("joint `{}` must be revolute, prismatic or fixed", j.name),
                });
            }
            _ => {}
        }
    }
    for lc in &stage.loop_closures {
        if !yaw_only(&lc.origin) {
            return Err(StageError::NotPlanar {
                joint: lc.joint.clone(),
                reason: "loop closure origin rotates the z axis".into(),
            });
        }
    }
    Ok(())
}

/// The tool must be rigid on the platform: only fixed joints between them.
fn check_tool_rigid(stage: &Stage) -> Result<(), StageError> {
    let mut link = stage.tool.as_str();
    while link != stage.platform {
        let j = stage
            .joints
            .iter()
            .find(|j| j.child == link)
            .ok_or_else(|| StageError::Topology {
                reason: format!(
                    "tool link `{}` is not rigidly attached to platform `{}`",
                    stage.tool, stage.platform
                ),
            })?;
        if j.kind != JointKind::Fixed {
            return Err(StageError::Topology {
                reason: format!("joint `{}` between platform and tool must be fixed", j.name),
            });
        }
        link = j.parent.as_str();
    }
    Ok(())
}

/// Follows each actuator's chain base → slider → hinge A → link → hinge B → platform and
/// reads its leg in the tool's home frame.
struct LegFinder<'a> {
    stage: &'a Stage,
    poses: &'a HomePoses,
    /// Tool home pose in the base frame.
    tool_home: Isometry3<f64>,
    /// Platform pose at the zero configuration, in the base frame.
    platform_pose: Isometry3<f64>,
}

impl LegFinder<'_> {
    /// The leg driven by actuator joint `act`.
    fn leg(&self, act: &JointInfo) -> Result<PlanarLeg, StageError> {
        let stage = self.stage;
        if act.parent != stage.base {
            return Err(StageError::Topology {
                reason: format!(
                    "actuator `{}` must be attached to the base `{}`",
                    act.name, stage.base
                ),
            });
        }
        let hinge_a = self.single_hinge(&act.child, "hinge (hinge A)")?;
        let hinge_b = self.single_hinge(&hinge_a.child, "hinge (hinge B)")?;
        let hinge_b_child_pose = self.poses.of(&hinge_b.child)?;
        if hinge_b.child != stage.platform {
            self.check_closure(act, hinge_b, &hinge_b_child_pose)?;
        }
        let a_world = self.poses.joint_frame(hinge_a)?;
        let b_world = self.poses.joint_frame(hinge_b)?;
        let u_world = self.poses.world_axis(act)?;
        let a0 = to_plane(&self.tool_home, &a_world.translation.vector);
        let b = to_plane(&self.tool_home, &b_world.translation.vector);
        let u3 = self.tool_home.rotation.inverse() * u_world;
        let u = Vector2::new(u3.x, u3.y).normalize();
        let length_m = (b - a0).norm();
        if (b - a0).dot(&u).abs() < 1e-6 * length_m {
            return Err(StageError::SingularLeg {
                joint: act.name.clone(),
            });
        }
        check_actuator_limits(act)?;
        let drive = act.actuator.clone().ok_or_else(|| StageError::Topology {
            reason: format!("actuator `{}` lost its drive data", act.name),
        })?;
        Ok(PlanarLeg {
            actuator: act.name.clone(),
            hinge_a: hinge_a.name.clone(),
            hinge_b: hinge_b.name.clone(),
            a0,
            u,
            b,
            length_m,
            stroke_m: (act.lower, act.upper),
            velocity_limit_m_per_s: act.velocity,
            hinge_limits_rad: [z_limits(hinge_a), z_limits(hinge_b)],
            drive,
        })
    }

    /// The one movable joint on `link`, which must be revolute (`what` names it in the error).
    fn single_hinge(&self, link: &str, what: &str) -> Result<&JointInfo, StageError> {
        let children: Vec<&JointInfo> = self
            .stage
            .joints
            .iter()
            .filter(|j| j.parent == link && j.kind != JointKind::Fixed)
            .collect();
        match children.as_slice() {
            [one] if one.kind == JointKind::Revolute => Ok(one),
            _ => Err(StageError::Topology {
                reason: format!("link `{link}` must carry exactly one revolute {what}"),
            }),
        }
    }

    /// Hinge B of `act`'s leg does not end on the platform: it must be cut by a loop closure
    /// that welds to the platform and closes at the zero configuration (`cut_pose`: the pose
    /// of hinge B's child frame).
    fn check_closure(
        &self,
        act: &JointInfo,
        hinge_b: &JointInfo,
        cut_pose: &Isometry3<f64>,
    ) -> Result<(), StageError> {
        let stage = self.stage;
        let lc = stage
            .loop_closures
            .iter()
            .find(|lc| lc.joint == hinge_b.name)
            .ok_or_else(|| StageError::Topology {
                reason: format!(
                    "hinge `{}` ends the leg of `{}` but is neither attached to the \
                     platform nor cut by a <flexstage:loop_closure>",
                    hinge_b.name, act.name
                ),
            })?;
        if lc.link != stage.platform {
            return Err(StageError::Topology {
                reason: format!(
                    "loop closure at `{}` must weld to the platform `{}`, not `{}`",
                    lc.joint, stage.platform, lc.link
                ),
            });
        }
        let expected = self.platform_pose * lc.origin;
        let d = expected.inverse() * cut_pose;
        let gap_m = d.translation.vector.norm();
        let angle_rad = d.rotation.angle();
        if gap_m > LOOP_GAP_TOL_M || angle_rad > PLANAR_TOL {
            return Err(StageError::LoopNotClosed {
                joint: lc.joint.clone(),
                gap_m,
                angle_rad,
            });
        }
        Ok(())
    }
}

/// An actuator joint needs `lower < upper` and `velocity > 0` in its `<limit>`; the error names
/// the three values.
fn check_actuator_limits(act: &JointInfo) -> Result<(), StageError> {
    if act.lower.partial_cmp(&act.upper) != Some(std::cmp::Ordering::Less) || act.velocity <= 0.0 {
        return Err(StageError::BadAttribute {
            element: format!("limit (joint `{}`)", act.name),
            attribute: "lower/upper/velocity".into(),
            value: format!("{} {} {}", act.lower, act.upper, act.velocity),
            reason: "an actuator needs lower < upper and velocity > 0".into(),
        });
    }
    Ok(())
}
