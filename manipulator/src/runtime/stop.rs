//! How a run ends: a safe stop and its reason ([`StopReason`]), or a failure that ends it
//! ([`RuntimeError`]).

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum StopReason {
    /// Every cycle of the plan (and the final hold) ran.
    Completed,
    /// A stop was requested (Ctrl-C, or the caller).
    Interrupted,
    /// An axis's readings were missing for more cycles in a row than tolerated.
    SensorSilence {
        /// The axis.
        axis: String,
        /// Consecutive cycles without its reading.
        cycles: u32,
    },
    /// A measured position left the axis's stroke.
    StrokeLimit {
        /// The axis.
        axis: String,
        /// Measured position, m.
        position_m: f64,
        /// Stroke, m.
        stroke_m: (f64, f64),
        /// Trajectory time, s.
        time_s: f64,
    },
    /// The tracking error exceeded its bound.
    TrackingError {
        /// The axis.
        axis: String,
        /// |measured − reference|, m.
        error_m: f64,
        /// The bound, m.
        limit_m: f64,
        /// Trajectory time, s.
        time_s: f64,
    },
    /// The stage reported a fault (EMCY, fault heartbeat, axis fault or safe-stop status).
    StageFault {
        /// What it reported.
        detail: String,
    },
    /// The bus failed (a send was refused).
    Bus {
        /// The error.
        detail: String,
    },
    /// At takeover an axis was farther from the plan's start than the approach may move it.
    StartOffset {
        /// The axis.
        axis: String,
        /// |found − plan start|, m.
        offset_m: f64,
        /// The largest offset allowed (configured, or what the approach's velocity and
        /// acceleration limits allow), m.
        limit_m: f64,
    },
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Completed => write!(f, "completed"),
            StopReason::Interrupted => write!(f, "interrupted (stop requested)"),
            StopReason::SensorSilence { axis, cycles } => write!(
                f,
                "sensor silence: no reading of axis `{axis}` for {cycles} consecutive cycles"
            ),
            StopReason::StrokeLimit {
                axis,
                position_m,
                stroke_m,
                time_s,
            } => write!(
                f,
                "stroke limit: axis `{axis}` measured {position_m:e} m outside [{:e}, {:e}] m at t = {time_s:.6} s",
                stroke_m.0, stroke_m.1
            ),
            StopReason::TrackingError {
                axis,
                error_m,
                limit_m,
                time_s,
            } => write!(
                f,
                "tracking error: axis `{axis}` |e| = {error_m:e} m > {limit_m:e} m at t = {time_s:.6} s"
            ),
            StopReason::StageFault { detail } => write!(f, "stage fault: {detail}"),
            StopReason::Bus { detail } => write!(f, "bus failure: {detail}"),
            StopReason::StartOffset {
                axis,
                offset_m,
                limit_m,
            } => write!(
                f,
                "start offset: axis `{axis}` found {offset_m:e} m from the plan's start, more than the {limit_m:e} m the approach may move"
            ),
        }
    }
}

/// Runtime failures (the run cannot go on, or its record cannot be written).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RuntimeError {
    /// A transport call failed outside the motion loop.
    #[error("CAN transport: {0}")]
    Transport(#[from] can_driver::Error),
    /// Writing the record failed.
    #[error("writing the record: {0}")]
    Io(#[from] std::io::Error),
    /// The stage node never heartbeated.
    #[error("no heartbeat from stage node {node} within {waited_s} s")]
    NoHeartbeat {
        /// The node id.
        node: u8,
        /// How long we waited, s.
        waited_s: f64,
    },
    /// A startup step timed out.
    #[error("startup: {step} did not happen within {waited_s} s{detail}")]
    StartupTimeout {
        /// What was awaited.
        step: &'static str,
        /// How long we waited, s.
        waited_s: f64,
        /// More detail (what is missing).
        detail: String,
    },
    /// The node refused a configuration value.
    #[error("stage node refused {parameter} = {value} {unit}: {status}")]
    ConfigRefused {
        /// The parameter.
        parameter: &'static str,
        /// The value written.
        value: f64,
        /// Its unit.
        unit: &'static str,
        /// The node's answer.
        status: &'static str,
    },
    /// The node is faulted or refused a request during startup.
    #[error("stage node fault during startup: {0}")]
    NodeFault(String),
    /// An axis's law could not be built (a [`Prepared`] whose configuration was changed
    /// after [`super::prepare`]).
    #[error("axis `{axis}`: law configuration: {source}")]
    Law {
        /// The axis.
        axis: String,
        /// What is wrong.
        source: axis_control::ConfigError,
    },
    /// The call does not fit the controller's state.
    #[error("controller is {0}")]
    WrongState(&'static str),
}
