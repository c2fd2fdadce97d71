//! Law tuning options shared by `flexstage run` and `flexstage demo`.

use manipulator::runtime::{DEFAULT_JERK_PSD, DEFAULT_TARGET_HZ, RuntimeConfig};

use super::positive_f64;

/// Tuning of the per-axis sampled law (the plant estimates and bounds come from the stage).
#[derive(Debug, Clone, clap::Args)]
pub struct LawArgs {
    /// Disturbance jerk density of the law's observer, V²/s³ (larger tracks hysteresis
    /// faster; the preflight stability check refuses values the loop cannot take at `--rate`).
    #[arg(long, value_name = "V2_PER_S3", default_value_t = DEFAULT_JERK_PSD, value_parser = positive_f64(), allow_hyphen_values = true)]
    pub jerk_psd: f64,
    /// Natural frequency w_n/2π of the target performance (11), Hz.
    #[arg(long, value_name = "HZ", default_value_t = DEFAULT_TARGET_HZ, value_parser = positive_f64(), allow_hyphen_values = true)]
    pub target_hz: f64,
    /// Relative uncertainty of the stage's PEA constants: the bounds (12) as δm/m̂ = δb/b̂ =
    /// δk/k̂ (default 0.3; Table I: 0.5). The stability check must hold over the whole box.
    #[arg(long, value_name = "FRACTION", value_parser = positive_f64(), allow_hyphen_values = true)]
    pub uncertainty: Option<f64>,
    /// Largest hysteresis slope dv_h/dx as a fraction of the PEA stiffness k̂: widens the
    /// stiffness range the law is centred on and checked over (default 0.9).
    #[arg(long, value_name = "FRACTION", value_parser = super::non_negative_f64(), allow_hyphen_values = true)]
    pub hysteresis_slope: Option<f64>,
    /// Damping ratio ζ of the target performance (11).
    #[arg(long, value_name = "ZETA", value_parser = positive_f64(), allow_hyphen_values = true)]
    pub target_zeta: Option<f64>,
}

impl LawArgs {
    /// Writes the options into `config`; options not given keep the config's values.
    pub fn apply(&self, config: &mut RuntimeConfig) {
        config.sampling.disturbance_jerk_psd = self.jerk_psd;
        config.law.target.omega_n_rad_s = 2.0 * std::f64::consts::PI * self.target_hz;
        if let Some(f) = self.uncertainty {
            config.law.dm_fraction = f;
            config.law.db_fraction = f;
            config.law.dk_fraction = f;
        }
        if let Some(f) = self.hysteresis_slope {
            config.law.dvh_slope_fraction = f;
        }
        if let Some(zeta) = self.target_zeta {
            config.law.target.zeta = zeta;
        }
    }
}
