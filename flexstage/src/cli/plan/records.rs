//! `axes.csv` and `tool.csv` of `flexstage plan`, written row by row as the samples are
//! checked: memory does not grow with the plan.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};

use manipulator::planner::ToolSample;

/// A CSV file being written, whose errors name it.
pub struct Records {
    writer: csv::Writer<BufWriter<File>>,
    path: String,
}

impl Records {
    fn create(path: &Path, header: &[String]) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut r = Self {
            writer: csv::Writer::from_writer(BufWriter::new(file)),
            path: path.display().to_string(),
        };
        r.row(header)?;
        Ok(r)
    }

    fn row<S: AsRef<[u8]>>(&mut self, fields: &[S]) -> Result<()> {
        self.writer
            .write_record(fields)
            .with_context(|| format!("writing {}", self.path))
    }

    /// `axes.csv`: `t_s`, then per axis `<axis>_x_m`, `<axis>_v_m_per_s`, `<axis>_a_m_per_s2`.
    pub fn axes(path: &Path, names: &[&str]) -> Result<Self> {
        let mut header = vec!["t_s".to_string()];
        for n in names {
            header.push(format!("{n}_x_m"));
            header.push(format!("{n}_v_m_per_s"));
            header.push(format!("{n}_a_m_per_s2"));
        }
        Self::create(path, &header)
    }

    /// One row of `axes.csv`: time, then (x_d, ẋ_d, ẍ_d) per axis.
    pub fn axis_row(&mut self, t_s: f64, per_axis: &[[f64; 3]]) -> Result<()> {
        let mut rec = vec![format!("{t_s:.9}")];
        for a in per_axis {
            rec.extend(a.iter().map(|v| format!("{v:e}")));
        }
        self.row(&rec)
    }

    /// `tool.csv`: the pose, velocity and acceleration against time.
    pub fn tool(path: &Path) -> Result<Self> {
        let header = [
            "t_s",
            "x_m",
            "y_m",
            "theta_rad",
            "vx_m_per_s",
            "vy_m_per_s",
            "omega_rad_per_s",
            "ax_m_per_s2",
            "ay_m_per_s2",
            "alpha_rad_per_s2",
        ];
        Self::create(path, &header.map(String::from))
    }

    /// One row of `tool.csv`.
    pub fn tool_row(&mut self, s: &ToolSample) -> Result<()> {
        let mut rec = vec![format!("{:.9}", s.t)];
        for v in [&s.pose, &s.vel, &s.acc] {
            rec.extend(v.iter().map(|c| format!("{c:e}")));
        }
        self.row(&rec)
    }

    /// Flushes the file.
    pub fn finish(mut self) -> Result<()> {
        self.writer
            .flush()
            .with_context(|| format!("writing {}", self.path))
    }
}
