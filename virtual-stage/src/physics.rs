//! The virtual stage's physics: per-axis PEA (8) with Bouc-Wen hysteresis, either uncoupled or
//! coupled through the stage's rapier mechanism.
//!
//! Both models report the actuator **joint coordinate** `q` of each axis (m): the PEA extension
//! `x` less its extension at the stage's home, `q = x − x₀` (`x₀ = rest_extension_m` of the
//! URDF `<flexstage:actuator>`). Both start at rest at home (`q = 0`, `q̇ = 0`, `h = 0`); home
//! is an equilibrium for the voltage `k·x₀` (25 V for the shipped stage).
//!
//! # Uncoupled ([`UncoupledStage`])
//!
//! Each axis on its own, eq. (8): `m ẍ + b ẋ + k x + v_h = v_in` with v_h the Bouc-Wen state
//! `h`, `ḣ = a ẋ − β |ẋ| h − γ ẋ |h|` ([`BoucWen`]). State `(x, ẋ, h)`, classical RK4 with
//! substeps of at most [`UncoupledStage::MAX_SUBSTEP_S`] (or
//! [`UncoupledStage::with_max_substep`]). Static solution for a constant
//! `v_in`: `x = (v_in − h)/k`.
//!
//! # Coupled ([`CoupledStage`]): the PEA as a force source on its slider
//!
//! Goldfarb & Celanovic's mechanical stage (`models::pea` docs) in force units:
//!
//! `F = T_em·(v_in − v_h) − k_z·x − b_z·ẋ`, with `k_z = T_em·k`, `b_z = T_em·b`, `m_z = T_em·m`,
//!
//! acting on the slider of its leg along the drive axis. The split:
//!
//! - `−k_z·q − b_z·q̇` (stiff: `k_z` is 100× the slider guide) goes **into the rapier model** as
//!   extra stiffness and damping of the actuator joint's flexure, which rapier integrates
//!   implicitly, and the PEA's moving mass `m_z` is lumped onto the slider body. This keeps the
//!   step stable at the mechanism's dt (an explicit force `−k_z·q` at dt = 1e-4 s with ≈ 30 g on
//!   the slider has ω·dt ≈ 1.8, at the edge of stability).
//! - `T_em·(v_in − v_h) − k_z·x₀` is the external force applied over each step (`v_in` averaged
//!   over the step; `v_h` from the previous step: Bouc-Wen's slope a = 3e5 V/m is 0.6 k, small
//!   beside the implicit `k_z`, and dissipative).
//!
//! `T_em` (N/V), unless configured, is taken from the URDF so that the PEA's blocked force at the
//! voltage of its full free stroke equals the actuator's `effort` limit:
//! `T_em = effort / (k · stroke)`. For the shipped stage `1000 N / (5e5 V/m · 100 µm) = 20 N/V`,
//! so `k_z = 1e7 N/m` (10 N/µm), `b_z = 400 N·s/m`, `m_z = 10 g`: the class of a 100 µm,
//! 10 × 10 mm stack (PI P-840.60/P-841.60 data sheets: 90 µm, ≈ 10 N/µm, 1000 N push force).
//!
//! The static solution for constant voltages is that of the stiffness model
//! [`manipulator::mechanism::tool_stiffness`] of the augmented stage ([`CoupledStage::augmented_stage`],
//! whose actuator joints carry `k_guide + k_z`) under the tool force `Jᵀ f`, with
//! `fᵢ = T_em (vᵢ − hᵢ) − k_z x₀`. The mechanism's flexures add stiffness and mass, so the axis
//! seen by the controller is stiffer (by ≈ 1 % for the shipped stage) and heavier (≈ 3×: slider,
//! link and a third of the platform on top of `m_z`) than eq. (8)'s constants say.
//!
//! Mechanism time advances in whole steps of its dt; a remainder shorter than one step waits
//! for the next call (its voltage-time integral is kept), so positions are those of the last
//! whole step, at most one dt old.

use models::hysteresis::BoucWen;
use models::integrate::rk4_substeps;
use models::pea::PeaParams;
use serde::{Deserialize, Serialize};

use manipulator::mechanism::{DynamicMechanism, DynamicsConfig, MechanismError};
use manipulator::stage::PlanarStage;

/// The physics behind a virtual stage node: voltages in, actuator positions out.
pub trait StagePhysics: Send {
    /// Number of axes.
    fn axes(&self) -> usize;

    /// Advances `dt_s` seconds with the amplifier voltages `voltages_v` (V, one per axis) held
    /// constant (zero-order hold). Missing entries count as 0 V.
    fn advance(&mut self, voltages_v: &[f64], dt_s: f64);

    /// Actuator joint position `q` of `axis`, m (home = 0); NaN for an axis that does not exist.
    fn position_m(&self, axis: usize) -> f64;

    /// Actuator joint velocity of `axis`, m/s; NaN for an axis that does not exist.
    fn velocity_m_per_s(&self, axis: usize) -> f64;

    /// Hysteresis voltage `v_h` of `axis`, V (0 without hysteresis).
    fn hysteresis_v(&self, axis: usize) -> f64;

    /// Simulated time the state has reached, s.
    fn time_s(&self) -> f64;

    /// A short name for logs (`"uncoupled PEA"`, `"coupled rapier"`).
    fn name(&self) -> &'static str;
}

impl<P: StagePhysics + ?Sized> StagePhysics for Box<P> {
    fn axes(&self) -> usize {
        (**self).axes()
    }
    fn advance(&mut self, voltages_v: &[f64], dt_s: f64) {
        (**self).advance(voltages_v, dt_s)
    }
    fn position_m(&self, axis: usize) -> f64 {
        (**self).position_m(axis)
    }
    fn velocity_m_per_s(&self, axis: usize) -> f64 {
        (**self).velocity_m_per_s(axis)
    }
    fn hysteresis_v(&self, axis: usize) -> f64 {
        (**self).hysteresis_v(axis)
    }
    fn time_s(&self) -> f64 {
        (**self).time_s()
    }
    fn name(&self) -> &'static str {
        (**self).name()
    }
}

/// Hysteresis of the virtual stage's PEAs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum NodeHysteresis {
    /// No hysteresis (v_h = 0).
    None,
    /// Bouc-Wen driven by the actuator velocity (the default, with [`BoucWen::default`]).
    BoucWen(BoucWen),
}

impl Default for NodeHysteresis {
    fn default() -> Self {
        Self::BoucWen(BoucWen::default())
    }
}

impl NodeHysteresis {
    fn bouc_wen(&self) -> Option<BoucWen> {
        match self {
            Self::None => None,
            Self::BoucWen(b) => Some(*b),
        }
    }
}

/// One axis's PEA: eq. (8) constants and the extension at home.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeaAxis {
    /// Constants m (V·s²/m), b (V·s/m), k (V/m) of eq. (8).
    pub pea: PeaParams,
    /// PEA extension at the stage's home (q = 0), m.
    pub rest_extension_m: f64,
}

impl PeaAxis {
    /// The three axes of a planar stage, from its `<flexstage:actuator>` data.
    pub fn from_stage(stage: &PlanarStage) -> [PeaAxis; 3] {
        stage.legs.clone().map(|leg| PeaAxis {
            pea: PeaParams {
                m: leg.drive.m_v_s2_per_m,
                b: leg.drive.b_v_s_per_m,
                k: leg.drive.k_v_per_m,
            },
            rest_extension_m: leg.drive.rest_extension_m,
        })
    }

    /// The voltage that holds this axis at home without hysteresis, `k·x₀`, V.
    pub fn home_voltage_v(&self) -> f64 {
        self.pea.k * self.rest_extension_m
    }
}

/// Per-axis PEA (8) with hysteresis, no coupling between axes; RK4 with substeps.
#[derive(Debug, Clone)]
pub struct UncoupledStage {
    axes: Vec<PeaAxis>,
    hysteresis: Option<BoucWen>,
    /// Per axis: (x extension m, ẋ m/s, h V).
    state: Vec<[f64; 3]>,
    time_s: f64,
    max_substep_s: f64,
}

impl UncoupledStage {
    /// Longest RK4 substep by default, s: ω·h = 0.16 for the paper's ω_n = 31 623 rad/s.
    pub const MAX_SUBSTEP_S: f64 = 5e-6;

    /// The same stage with RK4 substeps of at most `max_substep_s` (a non-positive or
    /// non-finite value keeps the current one). RK4 is stable to ω·h ≈ 2.8.
    pub fn with_max_substep(mut self, max_substep_s: f64) -> Self {
        if max_substep_s.is_finite() && max_substep_s > 0.0 {
            self.max_substep_s = max_substep_s;
        }
        self
    }

    /// Axes at rest at home (x = x₀, ẋ = 0, h = 0).
    pub fn new(axes: &[PeaAxis], hysteresis: NodeHysteresis) -> Self {
        Self {
            axes: axes.to_vec(),
            hysteresis: hysteresis.bouc_wen(),
            state: axes
                .iter()
                .map(|a| [a.rest_extension_m, 0.0, 0.0])
                .collect(),
            time_s: 0.0,
            max_substep_s: Self::MAX_SUBSTEP_S,
        }
    }

    /// The shipped-style stage's three axes, uncoupled.
    pub fn for_stage(stage: &PlanarStage, hysteresis: NodeHysteresis) -> Self {
        Self::new(&PeaAxis::from_stage(stage), hysteresis)
    }
}

impl StagePhysics for UncoupledStage {
    fn axes(&self) -> usize {
        self.axes.len()
    }

    fn advance(&mut self, voltages_v: &[f64], dt_s: f64) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let n = (dt_s / self.max_substep_s).ceil().max(1.0) as usize;
        let bw = self.hysteresis;
        for (i, (axis, y)) in self.axes.iter().zip(self.state.iter_mut()).enumerate() {
            let v = voltages_v.get(i).copied().unwrap_or(0.0);
            let p = axis.pea;
            let mut f = |_t: f64, s: &[f64; 3]| -> [f64; 3] {
                let h_dot = bw.map_or(0.0, |b| b.h_dot(s[1], s[2]));
                [s[1], p.acceleration(s[0], s[1], v, s[2], 0.0), h_dot]
            };
            rk4_substeps(&mut f, self.time_s, y, dt_s, n, &mut |_, _| {});
        }
        self.time_s += dt_s;
    }

    fn position_m(&self, axis: usize) -> f64 {
        match (self.state.get(axis), self.axes.get(axis)) {
            (Some(s), Some(a)) => s[0] - a.rest_extension_m,
            _ => f64::NAN,
        }
    }

    fn velocity_m_per_s(&self, axis: usize) -> f64 {
        self.state.get(axis).map_or(f64::NAN, |s| s[1])
    }

    fn hysteresis_v(&self, axis: usize) -> f64 {
        self.state.get(axis).map_or(f64::NAN, |s| s[2])
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn name(&self) -> &'static str {
        "uncoupled PEA"
    }
}

/// Settings of the coupled model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CoupledConfig {
    /// Rapier settings; `dynamics.dt_s` is the mechanism step (default 1e-4 s).
    pub dynamics: DynamicsConfig,
    /// Transduction ratio T_em, N/V; `None` = `effort / (k · stroke)` from the URDF (20 N/V for
    /// the shipped stage). Default `None`.
    pub transduction_n_per_v: Option<f64>,
    /// Hysteresis. Default Bouc-Wen.
    pub hysteresis: NodeHysteresis,
}

/// The PEA's force-unit constants on one leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeaForceModel {
    /// Transduction ratio T_em, N/V.
    pub transduction_n_per_v: f64,
    /// k_z = T_em·k, N/m.
    pub stiffness_n_per_m: f64,
    /// b_z = T_em·b, N·s/m.
    pub damping_n_s_per_m: f64,
    /// m_z = T_em·m, kg.
    pub mass_kg: f64,
    /// x₀, m.
    pub rest_extension_m: f64,
}

/// The PEAs acting on the legs of the rapier [`DynamicMechanism`].
pub struct CoupledStage {
    mechanism: DynamicMechanism,
    pea: [PeaForceModel; 3],
    hysteresis: Option<BoucWen>,
    h_v: [f64; 3],
    q_m: [f64; 3],
    qd_m_per_s: [f64; 3],
    dt_s: f64,
    pending_s: f64,
    pending_v_s: [f64; 3],
    steps: u64,
}

impl std::fmt::Debug for CoupledStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoupledStage")
            .field("pea", &self.pea)
            .field("q_m", &self.q_m)
            .field("h_v", &self.h_v)
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

impl CoupledStage {
    /// The PEA force models of the three legs (see the module docs for T_em).
    pub fn pea_force_models(
        stage: &PlanarStage,
        transduction_n_per_v: Option<f64>,
    ) -> [PeaForceModel; 3] {
        stage.legs.clone().map(|leg| {
            let d = &leg.drive;
            let stroke = leg.stroke_m.1 - leg.stroke_m.0;
            let effort = stage.stage.joint(&leg.actuator).map_or(0.0, |j| j.effort);
            let t = transduction_n_per_v.unwrap_or(effort / (d.k_v_per_m * stroke));
            PeaForceModel {
                transduction_n_per_v: t,
                stiffness_n_per_m: t * d.k_v_per_m,
                damping_n_s_per_m: t * d.b_v_s_per_m,
                mass_kg: t * d.m_v_s2_per_m,
                rest_extension_m: d.rest_extension_m,
            }
        })
    }

    /// The stage with each PEA folded in: actuator flexure stiffness `k_guide + k_z`, damping
    /// `c_guide + b_z` (`c_guide` from the URDF, or `2ζ√(k_guide·m)` as the mechanism does),
    /// slider mass `+ m_z`. Its [`manipulator::mechanism::tool_stiffness`] is the static model of the
    /// coupled stage.
    pub fn augmented_stage(
        stage: &PlanarStage,
        pea: &[PeaForceModel; 3],
        damping_ratio: f64,
    ) -> PlanarStage {
        let mut out = stage.clone();
        let s = &stage.stage;
        let mass = |l: &str| s.link(l).map_or(0.0, |l| l.mass_kg);
        for (leg, p) in stage.legs.iter().zip(pea) {
            let Some(act) = s.joint(&leg.actuator) else {
                continue;
            };
            let link = s.joint(&leg.hinge_a).map_or(0.0, |j| mass(&j.child));
            let m_mech = mass(&act.child) + link + mass(&s.platform) / 3.0;
            if let Some(j) = out.stage.joints.iter_mut().find(|j| j.name == act.name) {
                let (k, c) = j.flexure.map_or((0.0, 0.0), |f| (f.stiffness, f.damping));
                let c_guide = if c > 0.0 {
                    c
                } else {
                    2.0 * damping_ratio * (k * m_mech).sqrt()
                };
                j.flexure = Some(manipulator::stage::Flexure {
                    stiffness: k + p.stiffness_n_per_m,
                    damping: c_guide + p.damping_n_s_per_m,
                });
            }
            if let Some(l) = out.stage.links.iter_mut().find(|l| l.name == act.child) {
                l.mass_kg += p.mass_kg;
            }
        }
        out
    }

    /// Builds the coupled model at rest at home.
    pub fn new(stage: &PlanarStage, config: &CoupledConfig) -> Result<Self, MechanismError> {
        let pea = Self::pea_force_models(stage, config.transduction_n_per_v);
        let augmented = Self::augmented_stage(stage, &pea, config.dynamics.damping_ratio);
        let mechanism = DynamicMechanism::new(&augmented, &config.dynamics)?;
        Ok(Self {
            mechanism,
            pea,
            hysteresis: config.hysteresis.bouc_wen(),
            h_v: [0.0; 3],
            q_m: [0.0; 3],
            qd_m_per_s: [0.0; 3],
            dt_s: config.dynamics.dt_s,
            pending_s: 0.0,
            pending_v_s: [0.0; 3],
            steps: 0,
        })
    }

    /// The PEA force models in use.
    pub fn pea(&self) -> &[PeaForceModel; 3] {
        &self.pea
    }

    /// The mechanism (tool pose, loop gap).
    pub fn mechanism(&self) -> &DynamicMechanism {
        &self.mechanism
    }

    /// Mechanism steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    fn step(&mut self, v: [f64; 3]) {
        let mut f = [0.0; 3];
        for i in 0..3 {
            let p = &self.pea[i];
            f[i] = p.transduction_n_per_v * (v[i] - self.h_v[i])
                - p.stiffness_n_per_m * p.rest_extension_m;
        }
        self.mechanism.step(&f);
        self.steps += 1;
        let (q, qd) = self.mechanism.axis_state();
        for i in 0..3 {
            let dq = q[i] - self.q_m[i];
            if let Some(bw) = self.hysteresis {
                // Bouc-Wen in displacement form, dh = a dx − β|dx| h − γ dx |h|, in 4 sub-increments.
                let d = dq / 4.0;
                for _ in 0..4 {
                    let h = self.h_v[i];
                    self.h_v[i] = h + bw.a_v_per_m * d
                        - bw.beta_per_m * d.abs() * h
                        - bw.gamma_per_m * d * h.abs();
                }
            }
            self.q_m[i] = q[i];
            self.qd_m_per_s[i] = qd[i];
        }
    }
}

impl StagePhysics for CoupledStage {
    fn axes(&self) -> usize {
        3
    }

    fn advance(&mut self, voltages_v: &[f64], dt_s: f64) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        self.pending_s += dt_s;
        for i in 0..3 {
            self.pending_v_s[i] += voltages_v.get(i).copied().unwrap_or(0.0) * dt_s;
        }
        // A tolerance of 1e-6 step absorbs the round-off of summed Duration differences.
        while self.pending_s >= self.dt_s * (1.0 - 1e-6) {
            let v = self.pending_v_s.map(|x| x / self.pending_s);
            self.step(v);
            self.pending_s -= self.dt_s;
            for (p, v) in self.pending_v_s.iter_mut().zip(v) {
                *p -= v * self.dt_s;
            }
        }
        if self.pending_s <= 0.0 {
            self.pending_s = 0.0;
            self.pending_v_s = [0.0; 3];
        }
    }

    fn position_m(&self, axis: usize) -> f64 {
        self.q_m.get(axis).copied().unwrap_or(f64::NAN)
    }

    fn velocity_m_per_s(&self, axis: usize) -> f64 {
        self.qd_m_per_s.get(axis).copied().unwrap_or(f64::NAN)
    }

    fn hysteresis_v(&self, axis: usize) -> f64 {
        self.h_v.get(axis).copied().unwrap_or(f64::NAN)
    }

    fn time_s(&self) -> f64 {
        self.mechanism.time_s()
    }

    fn name(&self) -> &'static str {
        "coupled rapier"
    }
}
