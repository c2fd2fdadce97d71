//! The shipped 3-PRR stage's kinematics against geometry written out by hand from
//! `models/stages/flexstage_3prr.urdf`, not through `PlanarStage`'s extraction nor the solver's
//! formulas: a loop-closure residual of our own, its closed-form root per leg, exact values for
//! a few poses, and the Jacobian by finite differences of that residual.
//!
//! The geometry (base frame; the tool frame at home is the base frame, θ = 0):
//! - leg 1: `act_1` at (0.03, 0.015), yaw π, so the slider moves along u₁ = (−1, 0); hinge A
//!   is 0.01 m along u₁ from the joint origin: A₁(q) = (0.02, 0.015) + q u₁. The 0.02 m link
//!   ends at the platform, whose frame sits at hinge B₁ = (0, 0.015); the tool is 0.015 m below
//!   it, so b₁ = (0, 0.015) in the tool frame.
//! - leg 2: `act_2` at (−0.0279903810567666, 0.0184807621135332), yaw −π/3, u₂ = (½, −√3/2);
//!   A₂(0) = origin + 0.01 u₂; its cut frame is welded to the platform at
//!   (−0.0129903810567666, −0.0225), so b₂ = (−0.0129903810567666, −0.0075).
//! - leg 3: `act_3` at (−0.0020096189432334, −0.0334807621135332), yaw +π/3, u₃ = (½, √3/2);
//!   b₃ = (0.0129903810567666, −0.0075).
//!
//! Every link is 0.02 m (the `hinge_b` origins), so the closure of leg i is
//! |p + R(θ) bᵢ − Aᵢ(qᵢ)| = 0.02 m for the tool pose (p, θ).

use manipulator::kinematics::{PlanarKinematics, ToolVector};
use manipulator::stage::PlanarStage;
use nalgebra::{Matrix3, Vector2, Vector3};

const L: f64 = 0.02;

struct Leg {
    a0: Vector2<f64>,
    u: Vector2<f64>,
    b: Vector2<f64>,
}

fn legs() -> [Leg; 3] {
    let s3 = 3f64.sqrt() / 2.0;
    let leg = |origin: (f64, f64), u: (f64, f64), b: (f64, f64)| {
        let u = Vector2::new(u.0, u.1);
        Leg {
            a0: Vector2::new(origin.0, origin.1) + 0.01 * u,
            u,
            b: Vector2::new(b.0, b.1),
        }
    };
    [
        leg((0.03, 0.015), (-1.0, 0.0), (0.0, 0.015)),
        leg(
            (-0.0279903810567666, 0.0184807621135332),
            (0.5, -s3),
            (-0.0129903810567666, -0.0075),
        ),
        leg(
            (-0.0020096189432334, -0.0334807621135332),
            (0.5, s3),
            (0.0129903810567666, -0.0075),
        ),
    ]
}

/// Hinge B of `leg` for the tool pose (x, y, θ), base frame.
fn hinge_b(leg: &Leg, pose: &ToolVector) -> Vector2<f64> {
    let (s, c) = pose.z.sin_cos();
    Vector2::new(pose.x, pose.y)
        + Vector2::new(c * leg.b.x - s * leg.b.y, s * leg.b.x + c * leg.b.y)
}

/// The loop-closure residual |B − A(q)|² − L² of each leg, m².
fn residual(pose: &ToolVector, q: &Vector3<f64>) -> Vector3<f64> {
    let legs = legs();
    Vector3::from_fn(|i, _| {
        let d = hinge_b(&legs[i], pose) - (legs[i].a0 + q[i] * legs[i].u);
        d.norm_squared() - L * L
    })
}

/// The root of the residual near q = 0, per leg in closed form: with d = B − A(0) and
/// s = d · u, |d − q u|² = L² gives q = s − √(s² − |d|² + L²).
fn q_by_hand(pose: &ToolVector) -> Vector3<f64> {
    let legs = legs();
    Vector3::from_fn(|i, _| {
        let d = hinge_b(&legs[i], pose) - legs[i].a0;
        let s = d.dot(&legs[i].u);
        s - (s * s - d.norm_squared() + L * L).sqrt()
    })
}

fn kin() -> PlanarKinematics {
    PlanarKinematics::new(&PlanarStage::shipped().expect("shipped stage"))
}

/// Poses across the workspace: home, pure moves along x, y and θ, and mixed ones (µm, rad).
fn poses() -> Vec<ToolVector> {
    let mut v = vec![ToolVector::zeros()];
    for (x, y, t) in [
        (10.0, 0.0, 0.0),
        (-10.0, 0.0, 0.0),
        (0.0, 8.0, 0.0),
        (0.0, -8.0, 0.0),
        (0.0, 0.0, 4e2),
        (0.0, 0.0, -4e2),
        (5.0, -6.0, 1e2),
        (-7.0, 3.0, -2.5e2),
    ] {
        v.push(ToolVector::new(x * 1e-6, y * 1e-6, t * 1e-6));
    }
    v
}

#[test]
fn the_hand_geometry_closes_at_home() {
    for (i, leg) in legs().iter().enumerate() {
        let d = hinge_b(leg, &ToolVector::zeros()) - leg.a0;
        assert!(
            (d.norm() - L).abs() < 1e-15,
            "leg {i}: |B − A| = {}",
            d.norm()
        );
        // At home each link lies along its slider (hinge angles 0).
        assert!((d.normalize() - leg.u).norm() < 1e-12, "leg {i}");
    }
}

#[test]
fn a_pure_x_move_is_leg_one_retracting_by_the_same_amount() {
    // Leg 1 is along −x and its link along the same line: B₁ = (dx, 0.015), A₁ = (0.02 − q, 0.015),
    // so |B₁ − A₁| = 0.02 − q − dx = 0.02 gives q₁ = −dx exactly.
    let k = kin();
    for dx in [-10e-6, -1e-6, 2e-6, 10e-6] {
        let q = k.inverse(&ToolVector::new(dx, 0.0, 0.0)).expect("IK");
        assert!((q.x + dx).abs() < 1e-15, "dx {dx}: q₁ = {}", q.x);
    }
}

#[test]
fn inverse_kinematics_closes_the_hand_written_loops() {
    let k = kin();
    for pose in poses() {
        let q = k.inverse(&pose).expect("IK");
        let want = q_by_hand(&pose);
        assert!(
            (q - want).amax() < 1e-14,
            "pose {pose:?}: IK {q:?}, by hand {want:?}"
        );
        // |B − A|² − L² of 4e-17 m² is a closure error of 4e-17 / (2 L) = 1e-15 m (the URDF's
        // coordinates carry 16 digits, about 1e-18 m at 0.03 m).
        let r = residual(&pose, &q).amax();
        assert!(r < 4e-17, "pose {pose:?}: residual {r:e} m²");
    }
}

#[test]
fn forward_kinematics_finds_the_pose_whose_loops_the_joints_close() {
    let k = kin();
    for pose in poses() {
        let x = k.forward(&q_by_hand(&pose)).expect("FK");
        assert!(
            (x.xy() - pose.xy()).amax() < 1e-13 && (x.z - pose.z).abs() < 1e-11,
            "pose {pose:?}: FK {x:?}"
        );
    }
}

#[test]
fn the_jacobian_is_the_implicit_derivative_of_the_residual() {
    // r(x, q) = 0 defines q(x): J = dq/dx = −(∂r/∂q)⁻¹ ∂r/∂x, both by central differences of the
    // hand-written residual.
    let k = kin();
    for pose in poses() {
        let q = q_by_hand(&pose);
        let h_q = 1e-9;
        let h_x = [1e-9, 1e-9, 1e-7];
        let mut r_q = Matrix3::zeros();
        let mut r_x = Matrix3::zeros();
        for c in 0..3 {
            let mut dq = Vector3::zeros();
            dq[c] = h_q;
            r_q.set_column(
                c,
                &((residual(&pose, &(q + dq)) - residual(&pose, &(q - dq))) / (2.0 * h_q)),
            );
            let mut dx = ToolVector::zeros();
            dx[c] = h_x[c];
            r_x.set_column(
                c,
                &((residual(&(pose + dx), &q) - residual(&(pose - dx), &q)) / (2.0 * h_x[c])),
            );
        }
        let fd = -r_q.try_inverse().expect("∂r/∂q invertible") * r_x;
        let j = k.jacobian(&pose).expect("J");
        for c in 0..3 {
            let scale = fd.column(c).amax();
            for r in 0..3 {
                assert!(
                    (j[(r, c)] - fd[(r, c)]).abs() < 1e-6 * scale,
                    "pose {pose:?}: J[{r},{c}] = {}, from the residual {}",
                    j[(r, c)],
                    fd[(r, c)]
                );
            }
        }
    }
}
