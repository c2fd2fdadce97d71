//! Analytic kinematics of the shipped 3-PRR stage: IK/FK round trip over the workspace, the
//! Jacobian against finite differences, derivatives, conditioning and workspace membership.

use manipulator::kinematics::{KinematicsError, PlanarKinematics, ToolVector};
use manipulator::stage::PlanarStage;
use nalgebra::Vector3;
use proptest::prelude::*;

fn kin() -> PlanarKinematics {
    let stage = PlanarStage::shipped().expect("shipped stage loads");
    PlanarKinematics::new(&stage)
}

/// Joint-space samples covering the stroke box: an 11³ grid including all corners and faces.
fn joint_grid(k: &PlanarKinematics, n: usize) -> Vec<Vector3<f64>> {
    let s = k.strokes_m();
    let lerp = |(lo, hi): (f64, f64), i: usize| lo + (hi - lo) * i as f64 / (n - 1) as f64;
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for l in 0..n {
                out.push(Vector3::new(lerp(s[0], i), lerp(s[1], j), lerp(s[2], l)));
            }
        }
    }
    out
}

#[test]
fn ik_of_fk_is_identity_over_the_stroke_box() {
    let k = kin();
    let mut worst = 0.0f64;
    for q in joint_grid(&k, 11) {
        let x = k.forward(&q).expect("FK converges");
        let q2 = k.inverse(&x).expect("IK solves");
        worst = worst.max((q2 - q).amax());
    }
    assert!(worst < 1e-12, "worst |IK(FK(q)) - q| = {worst:e} m");
    // In practice it is at f64 round-off on a 20 mm link.
    assert!(worst < 1e-17, "worst |IK(FK(q)) - q| = {worst:e} m");
}

#[test]
fn fk_of_ik_is_identity_on_tool_samples() {
    let k = kin();
    for &(x, y, t) in &[
        (0.0, 0.0, 0.0),
        (20e-6, -10e-6, 5e-4),
        (-30e-6, 15e-6, -1e-3),
        (1e-9, 1e-9, 1e-7),
    ] {
        let pose = ToolVector::new(x, y, t);
        let q = k.inverse(&pose).expect("IK");
        let back = k.forward(&q).expect("FK");
        assert!((back - pose).xy().amax() < 1e-17, "{back:?} vs {pose:?}");
        assert!((back.z - pose.z).abs() < 1e-15);
    }
}

#[test]
fn home_maps_to_zero() {
    let k = kin();
    let q = k.inverse(&ToolVector::zeros()).expect("IK at home");
    assert!(q.amax() < 1e-17, "{q:?}");
}

#[test]
fn jacobian_matches_central_differences() {
    let k = kin();
    for q in joint_grid(&k, 3) {
        let x = k.forward(&q).expect("FK");
        let j = k.jacobian(&x).expect("J");
        let h = [1e-9, 1e-9, 1e-7];
        for c in 0..3 {
            let mut dx = ToolVector::zeros();
            dx[c] = h[c];
            let fd = (k.inverse(&(x + dx)).expect("IK+") - k.inverse(&(x - dx)).expect("IK-"))
                / (2.0 * h[c]);
            for r in 0..3 {
                let err = (fd[r] - j[(r, c)]).abs();
                let tol = 1e-6 * j.column(c).amax();
                assert!(
                    err < tol,
                    "J[{r},{c}] = {} vs fd {} at q {q:?}",
                    j[(r, c)],
                    fd[r]
                );
            }
        }
    }
}

#[test]
fn velocity_and_acceleration_match_differentiated_ik() {
    let k = kin();
    // A circular tool motion with rotation: X(t) = (r cos wt, r sin wt, a sin wt).
    let (r, w, a) = (20e-6, 2.0 * std::f64::consts::PI * 5.0, 5e-4);
    let pose = |t: f64| ToolVector::new(r * (w * t).cos(), r * (w * t).sin(), a * (w * t).sin());
    let vel = |t: f64| {
        ToolVector::new(
            -r * w * (w * t).sin(),
            r * w * (w * t).cos(),
            a * w * (w * t).cos(),
        )
    };
    let acc = |t: f64| {
        ToolVector::new(
            -r * w * w * (w * t).cos(),
            -r * w * w * (w * t).sin(),
            -a * w * w * (w * t).sin(),
        )
    };
    let h = 1e-5;
    for i in 0..20 {
        let t = 0.013 * i as f64;
        let s = k.inverse_full(&pose(t), &vel(t), &acc(t)).expect("IK");
        let qp = k.inverse(&pose(t + h)).expect("IK");
        let qm = k.inverse(&pose(t - h)).expect("IK");
        let fd_v = (qp - qm) / (2.0 * h);
        let fd_a = (qp - 2.0 * s.q + qm) / (h * h);
        assert!(
            (fd_v - s.qd).amax() < 1e-9 * 1e-3 + 1e-6 * s.qd.amax(),
            "{fd_v:?} {:?}",
            s.qd
        );
        assert!(
            (fd_a - s.qdd).amax() < 1e-4 * s.qdd.amax() + 1e-6,
            "{fd_a:?} {:?}",
            s.qdd
        );
    }
}

#[test]
fn conditioning_is_good_at_home_and_everywhere_in_the_workspace() {
    let k = kin();
    let c0 = k.conditioning(&ToolVector::zeros()).expect("cond");
    // The symmetric tangential 3-PRR is isotropic at home once θ is scaled by the hinge radius.
    assert!(c0.inverse_condition > 0.7, "{c0:?}");
    for q in joint_grid(&k, 5) {
        let x = k.forward(&q).expect("FK");
        let c = k.conditioning(&x).expect("cond");
        assert!(
            (c.inverse_condition - c0.inverse_condition).abs() < 0.01,
            "{c:?}"
        );
    }
}

#[test]
fn workspace_membership_names_the_limit() {
    let k = kin();
    assert!(k.in_workspace(&ToolVector::new(10e-6, -10e-6, 2e-4)));
    match k.check_workspace(&ToolVector::new(80e-6, 0.0, 0.0)) {
        Err(KinematicsError::OutOfLimit {
            joint,
            position,
            min,
            max,
        }) => {
            assert!(joint.starts_with("act_"), "{joint}");
            assert!(position > max || position < min);
        }
        other => panic!("expected OutOfLimit, got {other:?}"),
    }
    // A pose far outside the mechanism has no real IK solution at all.
    assert!(matches!(
        k.inverse(&ToolVector::new(0.1, 0.0, 0.0)),
        Err(KinematicsError::Unreachable { .. })
    ));
}

#[test]
fn workspace_extent_matches_the_strokes() {
    let k = kin();
    // Leg 1 drives along -x, so the x-extent is set by its 50 um stroke.
    let ex = k.workspace_extent(&ToolVector::new(1.0, 0.0, 0.0));
    assert!((ex - 50e-6).abs() < 1e-8, "x extent {ex:e}");
    // Pure rotation moves every slider by r_p·θ: 50 um / 15 mm.
    let et = k.workspace_extent(&ToolVector::new(0.0, 0.0, 1.0));
    assert!((et - 50e-6 / 15e-3).abs() < 1e-6, "θ extent {et:e}");
    for dir in [
        ToolVector::new(1.0, 0.0, 0.0),
        ToolVector::new(0.0, 1.0, 0.0),
        ToolVector::new(-1.0, 1.0, 0.0).normalize(),
    ] {
        let e = k.workspace_extent(&dir);
        assert!(k.in_workspace(&(dir * e * 0.999)));
        assert!(!k.in_workspace(&(dir * e * 1.001)));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Random joint vectors anywhere in the stroke box: IK(FK(q)) = q within 1e-12 m.
    #[test]
    fn ik_of_fk_random(q1 in -50e-6..50e-6f64, q2 in -50e-6..50e-6f64, q3 in -50e-6..50e-6f64) {
        let k = kin();
        let q = Vector3::new(q1, q2, q3);
        let x = k.forward(&q).expect("FK converges");
        let back = k.inverse(&x).expect("IK");
        prop_assert!((back - q).amax() < 1e-12, "{:e}", (back - q).amax());
    }
}
