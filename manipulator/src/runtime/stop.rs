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
    /// The stage reported a fault (EMCY, a heartbeat of a state other than operational, an
    /// axis fault or safe-stop status). The first one seen names the stop.
    StageFault {
        /// What it reported.
        detail: String,
    },
    /// A frame arrived on one of the controller's own ids, sent by another: an intruder, or a
    /// second master on the bus. Whatever that frame asked of the node is suspect from then
    /// on, so the run stops.
    IdCollision {
        /// The id and what it carries (`can_driver::collision::id_named`).
        id: String,
        /// The cycle in which it arrived.
        cycle: u64,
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
            StopReason::IdCollision { id, cycle } => write!(
                f,
                "ID collision: a frame on {id}, one of this controller's ids, from another sender in cycle {cycle}"
            ),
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
    /// A configuration value cannot be written: it is outside its object's range (checked
    /// before anything is sent).
    #[error("cannot configure {parameter}: {source}")]
    ConfigValue {
        /// The parameter.
        parameter: &'static str,
        /// What is wrong with its value.
        source: can_driver::Error,
    },
    /// The SDO transfer of a configuration parameter failed: the node aborted it (refused
    /// the value, or the read), or the controller did (no answer within the SDO timeout, an
    /// answer it could not take). `source` names the object, the abort code and its meaning
    /// (CiA 301 Table 22).
    #[error("stage node: {action} {parameter} = {value} {unit} failed: {source}")]
    ConfigTransfer {
        /// "writing" or "reading back".
        action: &'static str,
        /// The parameter.
        parameter: &'static str,
        /// The value written (or to be read back), in `unit`.
        value: f64,
        /// Its SI unit.
        unit: &'static str,
        /// The transfer's failure.
        source: can_driver::sdo::SdoError,
    },
    /// A parameter read back after the configuration holds another value than the one sent.
    #[error("stage node: {parameter} read back from {object} as {read} {unit}, sent {sent} {unit}")]
    ConfigMismatch {
        /// The parameter.
        parameter: &'static str,
        /// Its object.
        object: can_driver::sdo::ObjectAddress,
        /// The value sent, in `unit`.
        sent: f64,
        /// The value read back, in `unit`.
        read: f64,
        /// Their SI unit.
        unit: &'static str,
    },
    /// A parameter read back after the configuration does not decode.
    #[error("stage node: {parameter} read back from {object} as {bytes:02X?}: {source}")]
    ConfigReadBack {
        /// The parameter.
        parameter: &'static str,
        /// Its object.
        object: can_driver::sdo::ObjectAddress,
        /// The bytes read.
        bytes: Vec<u8>,
        /// Why they do not decode.
        source: can_driver::Error,
    },
    /// The node is not the device the controller drives: an identity object (CiA 301
    /// `0x1000`, `0x1018`) read at bring-up holds another value than the node's EDS gives.
    #[error(
        "stage node: {name} at {object} reads 0x{read:08X}, the flexstage EDS gives 0x{expected:08X}{compared}: not a node this controller drives"
    )]
    IdentityMismatch {
        /// What the object holds (e.g. "product code").
        name: &'static str,
        /// The object.
        object: can_driver::sdo::ObjectAddress,
        /// The value the EDS gives (the compared bits).
        expected: u32,
        /// The value read (the compared bits).
        read: u32,
        /// Which bits were compared, when not all (e.g. " (major version, bits 16–31)").
        compared: &'static str,
    },
    /// A PDO parameter read back after the bring-up wrote it holds another value.
    #[error(
        "stage node: {what} at {object} reads 0x{read:08X}, the bring-up wrote 0x{expected:08X}"
    )]
    PdoMismatch {
        /// The parameter, e.g. "TPDO1's mapping word".
        what: String,
        /// Its object.
        object: can_driver::sdo::ObjectAddress,
        /// The value written.
        expected: u32,
        /// The value read back.
        read: u32,
    },
    /// An axis's CiA 402 drive did not reach the state a controlword of the bring-up asks
    /// for.
    #[error(
        "stage node: axis {axis} is in {state} (statusword 0x{statusword:04X}) after {command}, not in {expected}"
    )]
    DriveState {
        /// The axis (0-based).
        axis: u8,
        /// The command written before (e.g. "Shutdown (controlword 0x0006)").
        command: &'static str,
        /// The state it should have entered.
        expected: axis_control::DriveState,
        /// The state the statusword codes ("no state" when it codes none).
        state: String,
        /// The statusword read.
        statusword: u16,
    },
    /// An SDO transfer of the bring-up other than a parameter's failed (an identity object, a
    /// drive's mode or controlword, a statusword): `source` names the object, the abort code
    /// and its meaning.
    #[error("stage node: {what} failed: {source}")]
    BringUpTransfer {
        /// The transfer, e.g. "writing controlword 0x0006 (Shutdown) of axis 0".
        what: String,
        /// The transfer's failure.
        source: can_driver::sdo::SdoError,
    },
    /// The SDO client cannot be set up (a step timeout of 0 s).
    #[error("SDO client: {0}")]
    SdoSetting(#[from] can_driver::sdo::SdoConfigError),
    /// A frame on one of the controller's own ids, from another sender, during the bring-up
    /// (the policy [`can_driver::CollisionPolicy::SafeStop`]): the start is refused.
    #[error(
        "ID collision during startup: a frame on {id}, one of this controller's ids, from another sender (another master or an intruder on the bus)"
    )]
    IdCollision {
        /// The id and what it carries.
        id: String,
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
