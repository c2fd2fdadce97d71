//! The quick stop option code, object 0x605A: what Quick stop active does (CiA 402-2,
//! object 0x605A value definition; the values flexstage supports are in the
//! [module docs](super)).

/// Which deceleration a stop ramp uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopRamp {
    /// The slow down ramp (the profile deceleration, 0x6084).
    SlowDown,
    /// The quick stop ramp (the quick stop deceleration, 0x6085).
    QuickStop,
}

/// The quick stop option codes flexstage supports (0x605A, INTEGER16).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum QuickStopOption {
    /// 0: disable the drive function at once (no ramp); transitions 11 and 12 in a row.
    DisableDrive,
    /// 1: slow down on the slow down ramp, then transition 12 to Switch on disabled.
    SlowDownThenDisable,
    /// 2 (the default): slow down on the quick stop ramp, then transition 12 to Switch on
    /// disabled.
    #[default]
    QuickStopThenDisable,
    /// 5: slow down on the slow down ramp and stay in Quick stop active.
    SlowDownAndStay,
    /// 6: slow down on the quick stop ramp and stay in Quick stop active.
    QuickStopAndStay,
}

/// The codes [`QuickStopOption::from_code`] accepts.
pub const SUPPORTED_QUICK_STOP_OPTIONS: [i16; 5] = [0, 1, 2, 5, 6];

/// A quick stop option code flexstage does not support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum QuickStopOptionError {
    /// `value` is not one of [`SUPPORTED_QUICK_STOP_OPTIONS`]: 3, 4, 7, 8 (stops on the current
    /// or voltage limit), 9–32767 (reserved) and −32768…−1 (manufacturer specific) are refused.
    #[error("quick stop option code (0x605A) = {value} is not supported; supported: {supported:?}")]
    Unsupported {
        /// The code given.
        value: i16,
        /// The codes supported.
        supported: [i16; 5],
    },
}

impl QuickStopOption {
    /// The option for `code`, or the error naming the code and the supported ones.
    pub const fn from_code(code: i16) -> Result<Self, QuickStopOptionError> {
        match code {
            0 => Ok(Self::DisableDrive),
            1 => Ok(Self::SlowDownThenDisable),
            2 => Ok(Self::QuickStopThenDisable),
            5 => Ok(Self::SlowDownAndStay),
            6 => Ok(Self::QuickStopAndStay),
            value => Err(QuickStopOptionError::Unsupported {
                value,
                supported: SUPPORTED_QUICK_STOP_OPTIONS,
            }),
        }
    }

    /// The option's code, the value of 0x605A.
    pub const fn code(self) -> i16 {
        match self {
            Self::DisableDrive => 0,
            Self::SlowDownThenDisable => 1,
            Self::QuickStopThenDisable => 2,
            Self::SlowDownAndStay => 5,
            Self::QuickStopAndStay => 6,
        }
    }

    /// The ramp the quick stop runs, or `None` for option 0, which has none.
    pub const fn ramp(self) -> Option<StopRamp> {
        match self {
            Self::DisableDrive => None,
            Self::SlowDownThenDisable | Self::SlowDownAndStay => Some(StopRamp::SlowDown),
            Self::QuickStopThenDisable | Self::QuickStopAndStay => Some(StopRamp::QuickStop),
        }
    }

    /// Whether the drive stays in Quick stop active once stopped (options 5 and 6), where
    /// Enable operation (transition 16) may resume; the others leave by transition 12.
    pub const fn stays_in_quick_stop(self) -> bool {
        matches!(self, Self::SlowDownAndStay | Self::QuickStopAndStay)
    }
}

impl TryFrom<i16> for QuickStopOption {
    type Error = QuickStopOptionError;

    fn try_from(code: i16) -> Result<Self, Self::Error> {
        Self::from_code(code)
    }
}
