//! Planar 3-PRR kinematics: closed-form inverse kinematics per leg, Newton forward kinematics,
//! the Jacobian, a conditioning measure and the workspace.
//!
//! # Conventions
//!
//! All quantities are SI (m, rad) in f64, expressed in the tool's *home* frame: the tool pose
//! `X = (x, y, θ)` is the displacement of the tool frame from its home pose (m, m, rad), and the
//! axis positions `q = (q₁, q₂, q₃)` are the actuator joint positions (m), zero at home.
//!
//! # Leg equations
//!
//! Leg i has hinge A on a slider at `Aᵢ(q) = a₀ᵢ + qᵢ·uᵢ` (`uᵢ` the unit drive direction) and hinge B
//! on the platform at `Pᵢ(X) = p + R(θ)·bᵢ`. The link between them is rigid, of length `Lᵢ`:
//!
//! ```text
//! (K1)  |Pᵢ − a₀ᵢ − qᵢ uᵢ|² = Lᵢ²
//! (K2)  qᵢ = uᵢ·dᵢ − sᵢ √((uᵢ·dᵢ)² − |dᵢ|² + Lᵢ²),   dᵢ = Pᵢ − a₀ᵢ,  sᵢ = sign(uᵢ·dᵢ at home)
//! (K3)  q̇ᵢ = eᵢ·Ṗᵢ / (eᵢ·uᵢ),                       eᵢ = Pᵢ − Aᵢ (the link vector)
//! (K4)  q̈ᵢ = (ėᵢ·ėᵢ + eᵢ·P̈ᵢ) / (eᵢ·uᵢ),              ėᵢ = Ṗᵢ − q̇ᵢ uᵢ
//! ```
//!
//! with `Ṗ = ṗ + θ̇ R(θ)bᵢ^⊥` and `P̈ = p̈ + θ̈ R(θ)bᵢ^⊥ − θ̇² R(θ)bᵢ` (`v^⊥ = (−v_y, v_x)`).
//! (K2) is the root of (K1) that is zero at home; (K3) gives the Jacobian rows
//! `Jᵢ = [eᵢ_x, eᵢ_y, eᵢ·(R bᵢ)^⊥] / (eᵢ·uᵢ)`, so `q̇ = J(X) Ẋ`.

use crate::stage::PlanarStage;
use nalgebra::{Matrix3, Vector2, Vector3};
use thiserror::Error;

/// Tool pose or velocity (x [m], y [m], θz [rad]) in the tool home frame, or their derivatives.
pub type ToolVector = Vector3<f64>;
/// Axis positions (m), velocities (m/s) or accelerations (m/s²), in leg order.
pub type AxisVector = Vector3<f64>;

/// Kinematics failures.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum KinematicsError {
    /// No real solution of (K1) for this leg: the platform hinge is farther from the slider line
    /// than the link length.
    #[error(
        "tool pose {pose:?} is unreachable for leg `{joint}` (discriminant {discriminant:e} m²)"
    )]
    Unreachable {
        /// Actuator joint of the leg.
        joint: String,
        /// Tool pose (m, m, rad).
        pose: [f64; 3],
        /// The negative discriminant of (K2), m².
        discriminant: f64,
    },
    /// A joint position is outside its limits.
    #[error("joint `{joint}` at {position:e} is outside [{min:e}, {max:e}]")]
    OutOfLimit {
        /// Joint name.
        joint: String,
        /// Position (m for actuators, rad for hinges).
        position: f64,
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
    },
    /// Newton's method did not converge.
    #[error(
        "forward kinematics did not converge in {iterations} iterations (residual {residual_m:e} m)"
    )]
    NoConvergence {
        /// Iterations used.
        iterations: usize,
        /// Largest remaining |IK(X) − q|, m.
        residual_m: f64,
    },
    /// The Jacobian is singular at this pose.
    #[error("Jacobian is singular at tool pose {pose:?}")]
    Singular {
        /// Tool pose (m, m, rad).
        pose: [f64; 3],
    },
}

/// Geometry of one leg, in the tool home frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    a0: Vector2<f64>,
    u: Vector2<f64>,
    b: Vector2<f64>,
    len2: f64,
    branch: f64,
    /// Link direction at home (unit), for hinge angles.
    e0: Vector2<f64>,
}

/// Joint limits used by the workspace check.
#[derive(Debug, Clone, PartialEq)]
struct LegLimits {
    name: String,
    hinge_names: [String; 2],
    stroke: (f64, f64),
    hinge: [(f64, f64); 2],
}

/// Conditioning of the Jacobian at a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditioning {
    /// Inverse condition number σ_min/σ_max of the homogenised Jacobian `J·diag(1, 1, L_c)`, in
    /// [0, 1]; 1 is isotropic, 0 singular. `L_c` is [`PlanarKinematics::characteristic_length_m`].
    pub inverse_condition: f64,
    /// Yoshikawa manipulability |det J| of the unscaled Jacobian, m/rad.
    pub manipulability: f64,
}

/// Result of [`PlanarKinematics::inverse_full`]: axis positions, velocities, accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisState {
    /// Positions q, m.
    pub q: AxisVector,
    /// Velocities q̇, m/s.
    pub qd: AxisVector,
    /// Accelerations q̈, m/s².
    pub qdd: AxisVector,
}

/// Closed-form / Newton kinematics of a planar 3-PRR stage.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarKinematics {
    legs: [Leg; 3],
    limits: [LegLimits; 3],
    char_len: f64,
}

#[inline]
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

#[inline]
fn rot(theta: f64, v: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

impl PlanarKinematics {
    /// Builds the kinematics of a checked planar stage.
    pub fn new(stage: &PlanarStage) -> Self {
        let mk = |l: &crate::stage::PlanarLeg| {
            let d0 = l.b - l.a0;
            Leg {
                a0: l.a0,
                u: l.u,
                b: l.b,
                len2: l.length_m * l.length_m,
                branch: d0.dot(&l.u).signum(),
                e0: d0 / l.length_m,
            }
        };
        let lim = |l: &crate::stage::PlanarLeg| LegLimits {
            name: l.actuator.clone(),
            hinge_names: [l.hinge_a.clone(), l.hinge_b.clone()],
            stroke: l.stroke_m,
            hinge: l.hinge_limits_rad,
        };
        let char_len = stage.legs.iter().map(|l| l.b.norm()).sum::<f64>() / 3.0;
        Self {
            legs: [mk(&stage.legs[0]), mk(&stage.legs[1]), mk(&stage.legs[2])],
            limits: [
                lim(&stage.legs[0]),
                lim(&stage.legs[1]),
                lim(&stage.legs[2]),
            ],
            char_len,
        }
    }

    /// Characteristic length `L_c` (mean radius of the platform hinges from the tool point, m) used
    /// to homogenise the Jacobian's rotation column.
    pub fn characteristic_length_m(&self) -> f64 {
        self.char_len
    }

    /// Axis names in leg order.
    pub fn axis_names(&self) -> [&str; 3] {
        [
            self.limits[0].name.as_str(),
            self.limits[1].name.as_str(),
            self.limits[2].name.as_str(),
        ]
    }

    /// Stroke limits (m) per axis.
    pub fn strokes_m(&self) -> [(f64, f64); 3] {
        [
            self.limits[0].stroke,
            self.limits[1].stroke,
            self.limits[2].stroke,
        ]
    }

    #[inline]
    fn leg_q(&self, i: usize, pose: &ToolVector) -> Result<f64, f64> {
        let l = &self.legs[i];
        let p = Vector2::new(pose.x, pose.y) + rot(pose.z, l.b);
        let d = p - l.a0;
        let ud = l.u.dot(&d);
        let disc = ud * ud - d.norm_squared() + l.len2;
        if disc < 0.0 {
            return Err(disc);
        }
        Ok(ud - l.branch * disc.sqrt())
    }

    /// Closed-form inverse kinematics (K2): axis positions q (m) for tool pose X.
    ///
    /// Does not check joint limits; see [`Self::check_workspace`].
    #[inline]
    pub fn inverse(&self, pose: &ToolVector) -> Result<AxisVector, KinematicsError> {
        let mut q = AxisVector::zeros();
        for i in 0..3 {
            q[i] = self
                .leg_q(i, pose)
                .map_err(|disc| KinematicsError::Unreachable {
                    joint: self.limits[i].name.clone(),
                    pose: [pose.x, pose.y, pose.z],
                    discriminant: disc,
                })?;
        }
        Ok(q)
    }

    /// Inverse kinematics with velocities and accelerations, (K2)–(K4).
    pub fn inverse_full(
        &self,
        pose: &ToolVector,
        vel: &ToolVector,
        acc: &ToolVector,
    ) -> Result<AxisState, KinematicsError> {
        let q = self.inverse(pose)?;
        let mut qd = AxisVector::zeros();
        let mut qdd = AxisVector::zeros();
        let (pd, pdd) = (Vector2::new(vel.x, vel.y), Vector2::new(acc.x, acc.y));
        for i in 0..3 {
            let l = &self.legs[i];
            let rb = rot(pose.z, l.b);
            let p = Vector2::new(pose.x, pose.y) + rb;
            let e = p - (l.a0 + q[i] * l.u);
            let eu = e.dot(&l.u);
            let p_dot = pd + vel.z * perp(rb);
            let p_ddot = pdd + acc.z * perp(rb) - vel.z * vel.z * rb;
            qd[i] = e.dot(&p_dot) / eu;
            let e_dot = p_dot - qd[i] * l.u;
            qdd[i] = (e_dot.norm_squared() + e.dot(&p_ddot)) / eu;
        }
        Ok(AxisState { q, qd, qdd })
    }

    /// Jacobian `J = ∂q/∂X` (rows: axes; columns: x [m], y [m], θ [rad]) at tool pose X, from (K3).
    pub fn jacobian(&self, pose: &ToolVector) -> Result<Matrix3<f64>, KinematicsError> {
        let q = self.inverse(pose)?;
        Ok(self.jacobian_at(pose, &q))
    }

    #[inline]
    fn jacobian_at(&self, pose: &ToolVector, q: &AxisVector) -> Matrix3<f64> {
        let mut j = Matrix3::zeros();
        for i in 0..3 {
            let l = &self.legs[i];
            let rb = rot(pose.z, l.b);
            let e = Vector2::new(pose.x, pose.y) + rb - (l.a0 + q[i] * l.u);
            let eu = e.dot(&l.u);
            j[(i, 0)] = e.x / eu;
            j[(i, 1)] = e.y / eu;
            j[(i, 2)] = e.dot(&perp(rb)) / eu;
        }
        j
    }

    /// Newton forward kinematics: the tool pose X with IK(X) = q, started from `guess`.
    ///
    /// Iterates `X ← X − J(X)⁻¹ (IK(X) − q)` until the step is below 1e-13 m (or rad·L_c). The
    /// convergence is quadratic, so the error after that step is ~|step|²/L ≈ 1e-24 m: f64
    /// round-off. From home, anywhere in the workspace converges in 3–4 iterations.
    pub fn forward_from(
        &self,
        q: &AxisVector,
        guess: &ToolVector,
    ) -> Result<ToolVector, KinematicsError> {
        const MAX_ITER: usize = 30;
        let mut x = *guess;
        let mut residual = f64::INFINITY;
        for it in 0..MAX_ITER {
            let qx = self.inverse(&x)?;
            let r = qx - q;
            residual = r.amax();
            let j = self.jacobian_at(&x, &qx);
            let step = j.lu().solve(&r).ok_or(KinematicsError::Singular {
                pose: [x.x, x.y, x.z],
            })?;
            x -= step;
            let size = step
                .x
                .abs()
                .max(step.y.abs())
                .max(step.z.abs() * self.char_len);
            if size < 1e-13 || (residual == 0.0 && it > 0) {
                return Ok(x);
            }
        }
        if residual < 1e-15 {
            return Ok(x);
        }
        Err(KinematicsError::NoConvergence {
            iterations: MAX_ITER,
            residual_m: residual,
        })
    }

    /// Newton forward kinematics started from home.
    pub fn forward(&self, q: &AxisVector) -> Result<ToolVector, KinematicsError> {
        self.forward_from(q, &ToolVector::zeros())
    }

    /// Conditioning of the Jacobian at a pose.
    pub fn conditioning(&self, pose: &ToolVector) -> Result<Conditioning, KinematicsError> {
        let j = self.jacobian(pose)?;
        let mut jh = j;
        for r in 0..3 {
            jh[(r, 2)] /= self.char_len;
        }
        let sv = jh.singular_values();
        let (mx, mn) = (sv.max(), sv.min());
        Ok(Conditioning {
            inverse_condition: if mx > 0.0 { mn / mx } else { 0.0 },
            manipulability: j.determinant().abs(),
        })
    }

    /// Hinge rotations (rad, about +z) of every leg at a pose: `[[A₁, B₁], [A₂, B₂], [A₃, B₃]]`.
    ///
    /// Hinge A turns with the link; hinge B turns by the platform rotation minus the link's.
    pub fn hinge_angles(&self, pose: &ToolVector) -> Result<[[f64; 2]; 3], KinematicsError> {
        let q = self.inverse(pose)?;
        let mut out = [[0.0; 2]; 3];
        for i in 0..3 {
            let l = &self.legs[i];
            let e = Vector2::new(pose.x, pose.y) + rot(pose.z, l.b) - (l.a0 + q[i] * l.u);
            let phi = (l.e0.perp(&e)).atan2(l.e0.dot(&e));
            out[i] = [phi, pose.z - phi];
        }
        Ok(out)
    }

    /// Checks that axis positions are within the actuator strokes.
    pub fn check_strokes(&self, q: &AxisVector) -> Result<(), KinematicsError> {
        for i in 0..3 {
            let (min, max) = self.limits[i].stroke;
            if !(q[i] >= min && q[i] <= max) {
                return Err(KinematicsError::OutOfLimit {
                    joint: self.limits[i].name.clone(),
                    position: q[i],
                    min,
                    max,
                });
            }
        }
        Ok(())
    }

    /// Workspace membership: the pose is reachable, every actuator is within its stroke and every
    /// hinge within its rotation limit. Returns the axis positions on success.
    pub fn check_workspace(&self, pose: &ToolVector) -> Result<AxisVector, KinematicsError> {
        let q = self.inverse(pose)?;
        self.check_strokes(&q)?;
        let h = self.hinge_angles(pose)?;
        for (angles, lim) in h.iter().zip(&self.limits) {
            for ((&angle, &(min, max)), name) in angles.iter().zip(&lim.hinge).zip(&lim.hinge_names)
            {
                if !(angle >= min && angle <= max) {
                    return Err(KinematicsError::OutOfLimit {
                        joint: name.clone(),
                        position: angle,
                        min,
                        max,
                    });
                }
            }
        }
        Ok(q)
    }

    /// `true` if [`Self::check_workspace`] accepts the pose.
    pub fn in_workspace(&self, pose: &ToolVector) -> bool {
        self.check_workspace(pose).is_ok()
    }

    /// Extent of the workspace along a tool direction through home: the largest `s ≥ 0` with
    /// `s·dir` in the workspace, found by bisection to 1e-12 relative (m for unit translation
    /// directions, rad for pure rotation).
    pub fn workspace_extent(&self, dir: &ToolVector) -> f64 {
        let scale = dir
            .x
            .abs()
            .max(dir.y.abs())
            .max(dir.z.abs() * self.char_len);
        if scale == 0.0 {
            return 0.0;
        }
        let mut hi = 1e-3 / scale;
        while self.in_workspace(&(dir * hi)) && hi < 1.0 {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.in_workspace(&(dir * mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-12 * hi {
                break;
            }
        }
        lo
    }
}
