//! Assembles the rapier world of a stage: bodies, multibody and impulse joints, flexure springs.

use super::{Leg, MechanismError, Mode, Model, SolverConfig, pose, v};
use crate::stage::{JointInfo, JointKind, PlanarLeg, Stage};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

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

/// A rapier world with the solver settings, no gravity and lengths in metres.
fn new_world(solver: &SolverConfig, dt: f64) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = dt;
    world.integration_parameters.num_solver_iterations = solver.substeps;
    world.integration_parameters.num_internal_pgs_iterations = solver.pgs_iterations;
    world.integration_parameters.length_unit = 1.0;
    world
}

/// A flexure spring on one multibody joint, set once the multibodies are assembled.
struct Spring {
    joint: MultibodyJointHandle,
    /// Rapier's spatial axis index of the joint's free axis (0: x translation, 3: x rotation).
    axis: usize,
    /// N/m or N·m/rad.
    stiffness: f64,
    /// N·s/m or N·m·s/rad.
    damping: f64,
}

/// Spring constants of a flexure: the URDF's stiffness and damping, the damping taken as
/// `c = 2ζ√(k·m)` when the URDF gives none (ζ: [`super::DynamicsConfig::damping_ratio`]).
struct FlexureConstants {
    damping_ratio: f64,
}

impl FlexureConstants {
    /// `(k, c)` of joint `j`, with `inertia` the mass (kg) or z inertia (kg·m²) it moves.
    fn of(&self, j: &JointInfo, inertia: f64) -> (f64, f64) {
        let (k, c_file) = j.flexure.map_or((0.0, 0.0), |f| (f.stiffness, f.damping));
        let c = if c_file > 0.0 {
            c_file
        } else {
            2.0 * self.damping_ratio * (k * inertia).sqrt()
        };
        (k, c)
    }
}

/// Builds the rapier world of a stage, one leg at a time: the bodies and joints in the order
/// rapier is given them, and the flexure springs to set at the end.
pub(super) struct ModelBuilder<'a> {
    stage: &'a Stage,
    /// World pose of every link at the zero configuration, m.
    poses: std::collections::HashMap<String, Isometry3<f64>>,
    world: PhysicsWorld,
    mode: Mode,
    flexures: FlexureConstants,
    platform: RigidBodyHandle,
    springs: Vec<Spring>,
}

impl<'a> ModelBuilder<'a> {
    /// The world with the platform body in it (kinematic or dynamic, as `mode` says).
    pub(super) fn new(
        stage: &'a Stage,
        solver: &SolverConfig,
        mode: Mode,
        dt: f64,
    ) -> Result<Self, MechanismError> {
        let poses = stage.zero_configuration_poses()?;
        let mut world = new_world(solver, dt);
        let platform_body = match mode {
            Mode::Kinematic => RigidBodyBuilder::kinematic_velocity_based(),
            Mode::Dynamic { .. } => RigidBodyBuilder::dynamic(),
        };
        let at = poses
            .get(&stage.platform)
            .copied()
            .unwrap_or_else(Isometry3::identity);
        let platform = world.insert_body(body_for(stage, &stage.platform, &at, platform_body));
        let damping_ratio = match mode {
            Mode::Dynamic { damping_ratio } => damping_ratio,
            Mode::Kinematic => 0.0,
        };
        Ok(Self {
            stage,
            poses,
            world,
            mode,
            flexures: FlexureConstants { damping_ratio },
            platform,
            springs: Vec::new(),
        })
    }

    /// World pose of `link` at the zero configuration (identity if it has none).
    fn at(&self, link: &str) -> Isometry3<f64> {
        self.poses
            .get(link)
            .copied()
            .unwrap_or_else(Isometry3::identity)
    }

    fn mass_of(&self, link: &str) -> f64 {
        self.stage.link(link).map_or(0.0, |l| l.mass_kg)
    }

    fn izz_of(&self, link: &str) -> f64 {
        self.stage.link(link).map_or(0.0, |l| l.inertia[(2, 2)])
    }

    fn dynamic(&self) -> bool {
        matches!(self.mode, Mode::Dynamic { .. })
    }

    fn joint(&self, name: &str) -> Result<&'a JointInfo, MechanismError> {
        self.stage
            .joint(name)
            .ok_or_else(|| MechanismError::MultibodyJoint {
                joint: name.to_string(),
            })
    }

    /// One leg: its ground, slider and link bodies, the slider and hinge A multibody joints,
    /// hinge B (to the platform), and in the dynamic model the flexure springs.
    pub(super) fn leg(&mut self, leg: &PlanarLeg) -> Result<Leg, MechanismError> {
        let act = self.joint(&leg.actuator)?;
        let ha = self.joint(&leg.hinge_a)?;
        let hb = self.joint(&leg.hinge_b)?;
        for l in [&act.child, &ha.child] {
            if self.mass_of(l) <= 0.0 {
                return Err(MechanismError::Massless { link: l.clone() });
            }
        }
        let ground = self
            .world
            .insert_body(RigidBodyBuilder::fixed().pose(pose(&self.at(&self.stage.base))));
        let slider_body = self.dynamic_body(&act.child);
        let link_body = self.dynamic_body(&ha.child);
        let slider_joint = self.multibody_joint(act, ground, slider_body)?;
        let hinge_a_joint = self.multibody_joint(ha, slider_body, link_body)?;
        let link_izz = self.izz_of(&ha.child);
        let closure = self.hinge_b(hb, link_body, link_izz)?;
        if self.dynamic() {
            let moving_mass = self.mass_of(&act.child)
                + self.mass_of(&ha.child)
                + self.mass_of(&self.stage.platform) / 3.0;
            self.spring(slider_joint, 0, act, moving_mass);
            self.spring(hinge_a_joint, 3, ha, link_izz);
        }
        let axis_world = self.at(&act.parent).rotation * (act.origin.rotation * act.axis);
        Ok(Leg {
            slider_body,
            slider_joint,
            closure,
            axis_world,
        })
    }

    /// A dynamic body for `link` at its zero-configuration pose.
    fn dynamic_body(&mut self, link: &str) -> RigidBodyHandle {
        let body = body_for(
            self.stage,
            link,
            &self.at(link),
            RigidBodyBuilder::dynamic(),
        );
        self.world.insert_body(body)
    }

    /// Joint `j` as a multibody joint from `b1` to `b2`.
    fn multibody_joint(
        &mut self,
        j: &JointInfo,
        b1: RigidBodyHandle,
        b2: RigidBodyHandle,
    ) -> Result<MultibodyJointHandle, MechanismError> {
        let (f1, f2) = frames(j);
        let g = GenericJointBuilder::new(locked(j.kind))
            .local_frame1(f1)
            .local_frame2(f2)
            .build();
        self.world
            .insert_multibody_joint(b1, b2, g)
            .ok_or_else(|| MechanismError::MultibodyJoint {
                joint: j.name.clone(),
            })
    }

    /// Records the flexure spring of `j` on its multibody joint `h` (spatial axis `axis`).
    fn spring(&mut self, h: MultibodyJointHandle, axis: usize, j: &JointInfo, inertia: f64) {
        let (stiffness, damping) = self.flexures.of(j, inertia);
        self.springs.push(Spring {
            joint: h,
            axis,
            stiffness,
            damping,
        });
    }

    /// Hinge B from the leg's link body to the platform. In the dynamic model a hinge of the
    /// tree is a multibody joint with its spring; otherwise (a loop cut, or the kinematic
    /// model) it is an impulse joint, returned as the leg's closure. `link_izz`: the link's z
    /// inertia, kg·m².
    fn hinge_b(
        &mut self,
        hb: &JointInfo,
        link_body: RigidBodyHandle,
        link_izz: f64,
    ) -> Result<Option<ImpulseJointHandle>, MechanismError> {
        let tree_platform = hb.child == self.stage.platform;
        if tree_platform && self.dynamic() {
            let h = self.multibody_joint(hb, link_body, self.platform)?;
            self.spring(h, 3, hb, link_izz);
            return Ok(None);
        }
        let (f1, _) = frames(hb);
        let cut = if tree_platform {
            Isometry3::identity()
        } else {
            self.stage
                .loop_closures
                .iter()
                .find(|lc| lc.joint == hb.name)
                .map(|lc| lc.origin)
                .unwrap_or_else(Isometry3::identity)
        };
        let a = Isometry3::from_parts(Translation3::identity(), align_x_to(&hb.axis));
        let mut g = GenericJointBuilder::new(locked(hb.kind))
            .local_frame1(f1)
            .local_frame2(pose(&(cut * a)));
        if self.dynamic() {
            // Measured (tests/mechanism.rs, static deflection): rapier 0.36's force-based
            // angular position motor on an impulse revolute joint acts with half the
            // stiffness and damping it is given at small angles (its error angle behaves
            // as θ/2). Hence the factor 2, so the hinge acts with k and c.
            let (k, c) = self.flexures.of(hb, link_izz);
            g = g
                .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                .motor_position(JointAxis::AngX, 0.0, 2.0 * k, 2.0 * c);
        }
        Ok(Some(self.world.insert_impulse_joint(
            link_body,
            self.platform,
            g.build(),
        )))
    }

    /// Clears rapier's default multibody damping, sets the flexure springs and dampers, and
    /// returns the model.
    pub(super) fn finish(mut self, legs: Vec<Leg>, tool_home: Isometry3<f64>) -> Model {
        for leg in &legs {
            if let Some((mb, _)) = self.world.multibody_joints.get_mut(leg.slider_joint) {
                mb.damping_mut().fill(0.0);
            }
        }
        for s in &self.springs {
            if let Some((mb, id)) = self.world.multibody_joints.get_mut(s.joint) {
                let dof = mb.link(id).map(|l| l.assembly_id());
                if let Some(link) = mb.link_mut(id) {
                    link.joint.set_spring(s.axis, s.stiffness, 0.0);
                }
                if let Some(dof) = dof {
                    mb.damping_mut()[dof] = s.damping;
                }
            }
        }
        let platform_from_tool = self.at(&self.stage.platform).inverse() * tool_home;
        let platform_com = self
            .stage
            .link(&self.stage.platform)
            .map_or_else(Vector3::zeros, |l| l.inertial_origin.translation.vector);
        Model {
            world: self.world,
            platform: self.platform,
            legs,
            tool_home,
            platform_from_tool,
            platform_com,
        }
    }
}
