//! The rapier (f64) model of a planar stage, built from the same URDF as the kinematics.
//!
//! Each leg is a multibody rooted on its own fixed ground body (prismatic actuator joint, hinge
//! A); the loops are closed with impulse revolute joints at hinge B. Two uses:
//!
//! - [`RapierMapper`]: the platform is kinematic and driven along a tool path, the legs follow,
//!   and the actuator joint coordinates are read back. It is the independent cross-check of the
//!   analytic inverse kinematics. The mapping is geometric, so the flexure springs are left out
//!   (they would only load the joints and widen the loop-closure gap).
//! - [`DynamicMechanism`]: actuator forces in, platform motion out. The platform is dynamic and
//!   belongs to leg 1's multibody (as in the URDF tree); every flexure is a spring: an implicit
//!   multibody joint spring on tree joints, a force-based position motor on the cut joints.
//!
//! Rapier settings follow what was measured at nanometre scale: f64 build (f32 rounds at
//! about 2 nm on a 20 mm part), force-based motors,
//! multibody default damping cleared, many solver iterations, gravity off (the stage is planar
//! and horizontal; out-of-plane loads are carried by the joints' locked axes). Lengths are in
//! metres, so `length_unit` stays 1.

mod builder;

use crate::kinematics::{AxisVector, ToolVector};
use crate::stage::PlanarStage;
use builder::ModelBuilder;
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use thiserror::Error;

/// Rapier model failures.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MechanismError {
    /// Rapier refused a multibody joint (it would close a loop inside a multibody).
    #[error("rapier refused multibody joint `{joint}`")]
    MultibodyJoint {
        /// The joint.
        joint: String,
    },
    /// A link the model needs has no body (massless link where a mass is required).
    #[error("link `{link}` needs a positive mass for the rapier model")]
    Massless {
        /// The link.
        link: String,
    },
    /// A time step that is not a positive number.
    #[error("invalid time step {dt_s} s: must be a positive number")]
    TimeStep {
        /// The requested step, s.
        dt_s: f64,
    },
    /// The stage description is inconsistent (see [`crate::stage::StageError`]).
    #[error(transparent)]
    Stage(#[from] crate::stage::StageError),
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig {
    /// Solver substeps per step (`num_solver_iterations`). Default 32.
    pub substeps: usize,
    /// PGS iterations per substep (`num_internal_pgs_iterations`). Default 8.
    pub pgs_iterations: usize,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            substeps: 32,
            pgs_iterations: 8,
        }
    }
}

fn v(x: &Vector3<f64>) -> Vector {
    Vector::new(x.x, x.y, x.z)
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        v(&iso.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

fn iso(p: &Pose) -> Isometry3<f64> {
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(p.translation.x, p.translation.y, p.translation.z),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

struct Leg {
    slider_body: RigidBodyHandle,
    slider_joint: MultibodyJointHandle,
    closure: Option<ImpulseJointHandle>,
    axis_world: Vector3<f64>,
}

/// A built rapier world for the stage.
struct Model {
    world: PhysicsWorld,
    platform: RigidBodyHandle,
    legs: Vec<Leg>,
    /// Platform body pose for a tool pose: `platform = tool_home · X · tool_in_platform⁻¹`.
    tool_home: Isometry3<f64>,
    platform_from_tool: Isometry3<f64>,
    /// Platform centre of mass in the platform frame, m.
    platform_com: Vector3<f64>,
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Kinematic,
    Dynamic { damping_ratio: f64 },
}

impl Model {
    fn build(
        stage: &PlanarStage,
        solver: &SolverConfig,
        mode: Mode,
        dt: f64,
    ) -> Result<Self, MechanismError> {
        let mut builder = ModelBuilder::new(&stage.stage, solver, mode, dt)?;
        let legs = stage
            .legs
            .iter()
            .map(|leg| builder.leg(leg))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(builder.finish(legs, stage.tool_home))
    }

    fn platform_pose_for(&self, x: &ToolVector) -> Isometry3<f64> {
        let d = Isometry3::from_parts(
            Translation3::new(x.x, x.y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), x.z),
        );
        self.tool_home * d * self.platform_from_tool.inverse()
    }

    fn tool_pose(&self) -> ToolVector {
        let p = self
            .world
            .bodies
            .get(self.platform)
            .map(|b| iso(b.position()))
            .unwrap_or_else(Isometry3::identity);
        let t = self.tool_home.inverse() * p * self.platform_from_tool;
        let (_, _, yaw) = t.rotation.euler_angles();
        ToolVector::new(t.translation.x, t.translation.y, yaw)
    }

    fn axis_state(&self) -> (AxisVector, AxisVector) {
        let mut q = AxisVector::zeros();
        let mut qd = AxisVector::zeros();
        for (i, leg) in self.legs.iter().enumerate() {
            if let Some((mb, id)) = self.world.multibody_joints.get(leg.slider_joint)
                && let Some(link) = mb.link(id)
            {
                q[i] = link.joint.coords()[0];
                qd[i] = mb.joint_velocity(link).get(0).copied().unwrap_or(0.0);
            }
        }
        (q, qd)
    }

    /// Largest loop-closure gap (m) over the impulse joints: distance between the joint anchors
    /// on the two bodies.
    fn loop_gap_m(&self) -> f64 {
        let mut gap: f64 = 0.0;
        for leg in &self.legs {
            let Some(h) = leg.closure else { continue };
            let Some(j) = self.world.impulse_joints.get(h) else {
                continue;
            };
            let (Some(b1), Some(b2)) = (
                self.world.bodies.get(j.body1()),
                self.world.bodies.get(j.body2()),
            ) else {
                continue;
            };
            let p1 = b1
                .position()
                .transform_point(j.data.local_frame1.translation);
            let p2 = b2
                .position()
                .transform_point(j.data.local_frame2.translation);
            gap = gap.max((p1 - p2).length());
        }
        gap
    }
}

/// Result of a rapier-stepped mapping.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RapierMapping {
    /// Axis positions per sample, m.
    pub q: Vec<AxisVector>,
    /// Axis velocities per sample (rapier's joint velocities), m/s.
    pub qd: Vec<AxisVector>,
    /// Largest loop-closure gap seen after any step, m.
    pub loop_gap_max_m: f64,
    /// Wall-clock cost per sample, s.
    pub seconds_per_sample: f64,
}

/// The rapier-stepped mapping: kinematic platform driven along a tool path, legs following.
///
/// The platform is a velocity-based kinematic body: each step it is placed exactly at the
/// previous pose and given the constant centre-of-mass velocity and angular velocity that
/// carry it exactly to the next one. (A position-based kinematic body was measured to skip
/// rotations of ~1e-8 rad per step, which left 0.25 nm of loop gap where the rotation reverses.)
pub struct RapierMapper {
    model: Model,
    last: ToolVector,
    dt_s: f64,
}

impl std::fmt::Debug for RapierMapper {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierMapper").finish_non_exhaustive()
    }
}

impl RapierMapper {
    /// Builds the model at home with time step `dt_s` (the trajectory's sample period).
    pub fn new(
        stage: &PlanarStage,
        solver: &SolverConfig,
        dt_s: f64,
    ) -> Result<Self, MechanismError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(MechanismError::TimeStep { dt_s });
        }
        Ok(Self {
            model: Model::build(stage, solver, Mode::Kinematic, dt_s)?,
            last: ToolVector::zeros(),
            dt_s,
        })
    }

    /// Moves the platform to `pose` over one step and returns the axis positions read back.
    pub fn step_to(&mut self, pose: &ToolVector) -> AxisVector {
        let current = self.model.platform_pose_for(&self.last);
        let target = self.model.platform_pose_for(pose);
        let com = nalgebra::Point3::from(self.model.platform_com);
        let linvel = (target * com - current * com) / self.dt_s;
        let world_axis = self.model.tool_home.rotation * Vector3::z();
        let angvel = world_axis * ((pose.z - self.last.z) / self.dt_s);
        if let Some(b) = self.model.world.bodies.get_mut(self.model.platform) {
            b.set_position(self::pose(&current), true);
            b.set_linvel(v(&linvel), true);
            b.set_angvel(v(&angvel), true);
        }
        self.model.world.step();
        self.last = *pose;
        self.model.axis_state().0
    }

    /// Current loop-closure gap, m.
    pub fn loop_gap_m(&self) -> f64 {
        self.model.loop_gap_m()
    }

    /// Axis (slider joint) velocities after the last step, m/s.
    pub fn axis_velocities(&self) -> AxisVector {
        self.model.axis_state().1
    }

    /// The tool pose of the last step (home before the first), m, m, rad.
    pub fn last_pose(&self) -> ToolVector {
        self.last
    }

    /// Maps a whole tool path (sampled at the mapper's `dt`) to axis positions.
    ///
    /// Before the first sample the platform is brought from home to the first pose over
    /// `lead_in_steps` steps (linear in pose), so a path that does not start at home still
    /// starts with the legs assembled.
    pub fn map(&mut self, poses: &[ToolVector], lead_in_steps: usize) -> RapierMapping {
        let start = std::time::Instant::now();
        let first = poses.first().copied().unwrap_or_else(ToolVector::zeros);
        for k in 1..=lead_in_steps {
            self.step_to(&(first * (k as f64 / lead_in_steps as f64)));
        }
        let mut out = RapierMapping::default();
        for p in poses {
            let q = self.step_to(p);
            let (_, qd) = self.model.axis_state();
            out.loop_gap_max_m = out.loop_gap_max_m.max(self.model.loop_gap_m());
            out.q.push(q);
            out.qd.push(qd);
        }
        let n = (poses.len() + lead_in_steps).max(1);
        out.seconds_per_sample = start.elapsed().as_secs_f64() / n as f64;
        out
    }
}

/// Settings of the dynamic model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsConfig {
    /// Solver settings.
    pub solver: SolverConfig,
    /// Time step, s. Default 1e-4 (10 kHz).
    pub dt_s: f64,
    /// Damping ratio used for every flexure whose URDF gives no damping: `c = 2ζ√(k·m)`, with `m`
    /// the moving mass behind a prismatic joint (slider + link + a third of the platform) or the
    /// link's z inertia behind a hinge. Default 0.02 (aluminium flexures: 0.5–5 %).
    pub damping_ratio: f64,
}

impl Default for DynamicsConfig {
    fn default() -> Self {
        Self {
            solver: SolverConfig::default(),
            dt_s: 1e-4,
            damping_ratio: 0.02,
        }
    }
}

/// The dynamic model: actuator forces in, platform motion out.
pub struct DynamicMechanism {
    model: Model,
    time_s: f64,
}

impl std::fmt::Debug for DynamicMechanism {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DynamicMechanism")
            .field("time_s", &self.time_s)
            .finish_non_exhaustive()
    }
}

impl DynamicMechanism {
    /// Builds the model at rest at home.
    pub fn new(stage: &PlanarStage, config: &DynamicsConfig) -> Result<Self, MechanismError> {
        if !(config.dt_s.is_finite() && config.dt_s > 0.0) {
            return Err(MechanismError::TimeStep { dt_s: config.dt_s });
        }
        Ok(Self {
            model: Model::build(
                stage,
                &config.solver,
                Mode::Dynamic {
                    damping_ratio: config.damping_ratio,
                },
                config.dt_s,
            )?,
            time_s: 0.0,
        })
    }

    /// Advances one time step with the net PEA force on each slider, along its drive axis (N).
    ///
    /// The PEA's own electromechanics (voltage → force, its stiffness and hysteresis) belong to
    /// the PEA model in `models`; this model carries the mechanism's masses and flexures.
    pub fn step(&mut self, actuator_forces_n: &[f64; 3]) {
        for (leg, f) in self.model.legs.iter().zip(actuator_forces_n) {
            if let Some(b) = self.model.world.bodies.get_mut(leg.slider_body) {
                b.reset_forces(true);
                b.add_force(v(&(leg.axis_world * *f)), true);
            }
        }
        self.model.world.step();
        self.time_s += self.model.world.integration_parameters.dt;
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Tool pose (displacement from home: m, m, rad).
    pub fn tool_pose(&self) -> ToolVector {
        self.model.tool_pose()
    }

    /// Actuator joint positions (m) and velocities (m/s).
    pub fn axis_state(&self) -> (AxisVector, AxisVector) {
        self.model.axis_state()
    }

    /// Loop-closure gap of the cut joints, m.
    pub fn loop_gap_m(&self) -> f64 {
        self.model.loop_gap_m()
    }
}

/// Stiffness seen at the tool, `K_X = Jᵀ K_q J + Σ k_h (∂φ_h/∂X)ᵀ(∂φ_h/∂X)` (N/m, N/rad, N·m/rad),
/// linearised at home: the static model the dynamic mechanism must settle to. `∂φ/∂X` is taken
/// by central differences of [`crate::kinematics::PlanarKinematics::hinge_angles`].
pub fn tool_stiffness(
    stage: &PlanarStage,
) -> Result<Matrix3<f64>, crate::kinematics::KinematicsError> {
    let kin = crate::kinematics::PlanarKinematics::new(stage);
    let zero = ToolVector::zeros();
    let j = kin.jacobian(&zero)?;
    let stiff = |name: &str| {
        stage
            .stage
            .joint(name)
            .and_then(|j| j.flexure)
            .map_or(0.0, |f| f.stiffness)
    };
    let mut k = Matrix3::zeros();
    for (i, leg) in stage.legs.iter().enumerate() {
        let row = j.row(i);
        k += row.transpose() * row * stiff(&leg.actuator);
    }
    let h = [1e-9, 1e-9, 1e-7];
    let mut dphi = [[Vector3::zeros(); 2]; 3];
    for c in 0..3 {
        let mut dx = ToolVector::zeros();
        dx[c] = h[c];
        let p = kin.hinge_angles(&dx)?;
        let m = kin.hinge_angles(&(-dx))?;
        for i in 0..3 {
            for s in 0..2 {
                dphi[i][s][c] = (p[i][s] - m[i][s]) / (2.0 * h[c]);
            }
        }
    }
    for (i, leg) in stage.legs.iter().enumerate() {
        for (s, name) in [&leg.hinge_a, &leg.hinge_b].into_iter().enumerate() {
            k += dphi[i][s] * dphi[i][s].transpose() * stiff(name);
        }
    }
    Ok(k)
}

/// Generalised tool force produced by actuator forces: `F_X = Jᵀ f` (virtual work), at home.
pub fn tool_force(
    stage: &PlanarStage,
    actuator_forces_n: &AxisVector,
) -> Result<ToolVector, crate::kinematics::KinematicsError> {
    let kin = crate::kinematics::PlanarKinematics::new(stage);
    Ok(kin.jacobian(&ToolVector::zeros())?.transpose() * actuator_forces_n)
}
