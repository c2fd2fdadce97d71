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

use crate::kinematics::{AxisVector, ToolVector};
use crate::stage::{JointInfo, JointKind, PlanarStage, Stage};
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

/// Rotation taking the local x axis onto `axis` (rapier's free joint axis is the frame's x).
fn align_x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // axis = −x: half turn about z.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

/// Joint frames `(in parent body, in child body)` for a URDF joint whose child body frame is the
/// joint frame, with the joint axis mapped to the frames' x.
fn frames(j: &JointInfo) -> (Pose, Pose) {
    let a = Isometry3::from_parts(Translation3::identity(), align_x_to(&j.axis));
    (pose(&(j.origin * a)), pose(&a))
}

fn locked(kind: JointKind) -> JointAxesMask {
    match kind {
        JointKind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
        JointKind::Revolute => JointAxesMask::LOCKED_REVOLUTE_AXES,
        _ => JointAxesMask::LOCKED_FIXED_AXES,
    }
}

fn body_for(stage: &Stage, link: &str, at: &Isometry3<f64>, body: RigidBodyBuilder) -> RigidBody {
    let mut b = body.pose(pose(at));
    if let Some(l) = stage.link(link)
        && l.mass_kg > 0.0
    {
        let r = l.inertial_origin.rotation.to_rotation_matrix();
        let i: Matrix3<f64> = r.matrix() * l.inertia * r.matrix().transpose();
        let m = Matrix::from_cols_array(&[
            i[(0, 0)],
            i[(1, 0)],
            i[(2, 0)],
            i[(0, 1)],
            i[(1, 1)],
            i[(2, 1)],
            i[(0, 2)],
            i[(1, 2)],
            i[(2, 2)],
        ]);
        b = b.additional_mass_properties(MassProperties::with_inertia_matrix(
            v(&l.inertial_origin.translation.vector),
            l.mass_kg,
            m,
        ));
    }
    b.build()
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
        let s = &stage.stage;
        let poses = s.zero_configuration_poses()?;
        let at = |l: &str| poses.get(l).copied().unwrap_or_else(Isometry3::identity);
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = solver.substeps;
        world.integration_parameters.num_internal_pgs_iterations = solver.pgs_iterations;
        world.integration_parameters.length_unit = 1.0;

        let platform_body = match mode {
            Mode::Kinematic => RigidBodyBuilder::kinematic_velocity_based(),
            Mode::Dynamic { .. } => RigidBodyBuilder::dynamic(),
        };
        let platform = world.insert_body(body_for(s, &s.platform, &at(&s.platform), platform_body));
        let damping_ratio = match mode {
            Mode::Dynamic { damping_ratio } => damping_ratio,
            Mode::Kinematic => 0.0,
        };
        let mass_of = |link: &str| s.link(link).map_or(0.0, |l| l.mass_kg);
        let izz_of = |link: &str| s.link(link).map_or(0.0, |l| l.inertia[(2, 2)]);
        let mut legs = Vec::new();
        let mut springs: Vec<(MultibodyJointHandle, usize, f64, f64)> = Vec::new();
        for leg in &stage.legs {
            let joint = |name: &str| {
                s.joint(name).ok_or_else(|| MechanismError::MultibodyJoint {
                    joint: name.to_string(),
                })
            };
            let act = joint(&leg.actuator)?;
            let ha = joint(&leg.hinge_a)?;
            let hb = joint(&leg.hinge_b)?;
            for l in [&act.child, &ha.child] {
                if mass_of(l) <= 0.0 {
                    return Err(MechanismError::Massless { link: l.clone() });
                }
            }
            let ground = world.insert_body(RigidBodyBuilder::fixed().pose(pose(&at(&s.base))));
            let slider_body = world.insert_body(body_for(
                s,
                &act.child,
                &at(&act.child),
                RigidBodyBuilder::dynamic(),
            ));
            let link_body = world.insert_body(body_for(
                s,
                &ha.child,
                &at(&ha.child),
                RigidBodyBuilder::dynamic(),
            ));
            let mb = |world: &mut PhysicsWorld, j: &JointInfo, b1, b2| {
                let (f1, f2) = frames(j);
                let g = GenericJointBuilder::new(locked(j.kind))
                    .local_frame1(f1)
                    .local_frame2(f2)
                    .build();
                world.insert_multibody_joint(b1, b2, g).ok_or_else(|| {
                    MechanismError::MultibodyJoint {
                        joint: j.name.clone(),
                    }
                })
            };
            let slider_joint = mb(&mut world, act, ground, slider_body)?;
            let hinge_a_joint = mb(&mut world, ha, slider_body, link_body)?;
            // Spring data: (joint, spatial axis index, stiffness, damping).
            let k_of = |j: &JointInfo| j.flexure.map_or((0.0, 0.0), |f| (f.stiffness, f.damping));
            let c_of = |k: f64, c_file: f64, inertia: f64| {
                if c_file > 0.0 {
                    c_file
                } else {
                    2.0 * damping_ratio * (k * inertia).sqrt()
                }
            };
            let mut closure = None;
            let tree_platform = hb.child == s.platform;
            if tree_platform && matches!(mode, Mode::Dynamic { .. }) {
                let h = mb(&mut world, hb, link_body, platform)?;
                let (k, c) = k_of(hb);
                springs.push((h, 3, k, c_of(k, c, izz_of(&ha.child))));
            } else {
                let (f1, _) = frames(hb);
                let cut = if tree_platform {
                    Isometry3::identity()
                } else {
                    s.loop_closures
                        .iter()
                        .find(|lc| lc.joint == hb.name)
                        .map(|lc| lc.origin)
                        .unwrap_or_else(Isometry3::identity)
                };
                let a = Isometry3::from_parts(Translation3::identity(), align_x_to(&hb.axis));
                let mut g = GenericJointBuilder::new(locked(hb.kind))
                    .local_frame1(f1)
                    .local_frame2(pose(&(cut * a)));
                if let Mode::Dynamic { .. } = mode {
                    // Measured (tests/mechanism.rs, static deflection): rapier 0.36's force-based
                    // angular position motor on an impulse revolute joint acts with half the
                    // stiffness and damping it is given at small angles (its error angle behaves
                    // as θ/2). Hence the factor 2, so the hinge acts with k and c.
                    let (k, c) = k_of(hb);
                    let c = c_of(k, c, izz_of(&ha.child));
                    g = g
                        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                        .motor_position(JointAxis::AngX, 0.0, 2.0 * k, 2.0 * c);
                }
                closure = Some(world.insert_impulse_joint(link_body, platform, g.build()));
            }
            if let Mode::Dynamic { .. } = mode {
                let (k, c) = k_of(act);
                let m = mass_of(&act.child) + mass_of(&ha.child) + mass_of(&s.platform) / 3.0;
                springs.push((slider_joint, 0, k, c_of(k, c, m)));
                let (k, c) = k_of(ha);
                springs.push((hinge_a_joint, 3, k, c_of(k, c, izz_of(&ha.child))));
            }
            let axis_world = at(&act.parent).rotation * (act.origin.rotation * act.axis);
            legs.push(Leg {
                slider_body,
                slider_joint,
                closure,
                axis_world,
            });
        }
        // Clear rapier's default multibody damping, then set the flexure springs and dampers.
        let handles: Vec<MultibodyJointHandle> = legs.iter().map(|l| l.slider_joint).collect();
        for h in &handles {
            if let Some((mb, _)) = world.multibody_joints.get_mut(*h) {
                mb.damping_mut().fill(0.0);
            }
        }
        for (h, axis, k, c) in springs {
            if let Some((mb, id)) = world.multibody_joints.get_mut(h) {
                let dof = mb.link(id).map(|l| l.assembly_id());
                if let Some(link) = mb.link_mut(id) {
                    link.joint.set_spring(axis, k, 0.0);
                }
                if let Some(dof) = dof {
                    mb.damping_mut()[dof] = c;
                }
            }
        }
        let tool_home = stage.tool_home;
        let platform_from_tool = at(&s.platform).inverse() * tool_home;
        let platform_com = s
            .link(&s.platform)
            .map_or_else(Vector3::zeros, |l| l.inertial_origin.translation.vector);
        Ok(Self {
            world,
            platform,
            legs,
            tool_home,
            platform_from_tool,
            platform_com,
        })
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
