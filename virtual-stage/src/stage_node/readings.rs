//! The node's readings: each axis's sensor (with the stuck-sensor injection), the reading
//! frames' sequence numbers and status bits, and the drop injection's seeded draws. It turns
//! positions and amplifier statuses into the readings of one SYNC (sent as the TPDOs,
//! `pdos.rs`, or as one packed CAN FD frame).

use can_driver::protocol::{AxisReading, AxisSample, POSITION_LSB_M, PackedReadings, Statusword};
use can_driver::{MAX_AXES, Message, NodeId};
use models::sensor::Sensor;

use super::amplifiers::AmplifierStatus;
use crate::config::{FaultConfig, StuckSensor};

/// The reading of node `node`'s axis with amplifier status `amp`, sample `y_m` (m) and
/// sequence `seq`.
fn reading(node: NodeId, amp: &AmplifierStatus, y_m: f64, seq: u8) -> AxisReading {
    let (sensor_bits, position_m) = wire_position(y_m);
    AxisReading {
        node,
        axis: amp.axis,
        seq,
        statusword: Statusword(amp.statusword | sensor_bits),
        applied_seq: amp.applied_seq,
        position_m,
    }
}

/// Largest position the wire carries, m (`i32` of 1 pm).
const POSITION_MAX_M: f64 = i32::MAX as f64 * POSITION_LSB_M;

/// SplitMix64 (Steele, Lea & Flood 2014): the seeded draws of the drop injection.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    /// A draw uniform in [0, 1), 53 bits.
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The sensors and the reading frames of a node.
#[derive(Debug)]
pub(crate) struct Readings {
    node: NodeId,
    sensors: Vec<Sensor>,
    /// The stuck sensor's last fresh sample, m.
    held_m: Option<f64>,
    stuck: Option<StuckSensor>,
    /// Next seq of each axis's `AXIS_READING`.
    axis_seq: Vec<u8>,
    /// Whether a reading was taken (so the sequence of the last is `axis_seq − 1`).
    taken: bool,
    /// Each axis's sample at the last SYNC, m; `None` before the first.
    last_m: Option<[f64; MAX_AXES]>,
    /// Next seq of the `PACKED_READINGS` stream.
    packed_seq: u8,
    packed: bool,
    drop_rate: f64,
    drop_draws: SplitMix64,
}

impl Readings {
    /// The readings of node `node` from `sensors` (axis i at index i): one `PACKED_READINGS`
    /// per SYNC when `packed`, else one `AXIS_READING` per axis.
    pub(crate) fn new(
        node: NodeId,
        sensors: Vec<Sensor>,
        packed: bool,
        faults: &FaultConfig,
    ) -> Self {
        Self {
            node,
            axis_seq: vec![0; sensors.len()],
            taken: false,
            last_m: None,
            sensors,
            held_m: None,
            stuck: faults.stuck_sensor,
            packed_seq: 0,
            packed,
            drop_rate: faults.drop_rate,
            drop_draws: SplitMix64(faults.drop_seed),
        }
    }

    /// Samples every sensor at the actuator positions `positions_m` (m) in SYNC `cycle`; the
    /// stuck sensor repeats its sample of `after_cycle` from then on.
    pub(crate) fn sample(&mut self, cycle: u64, positions_m: &[f64]) -> [f64; MAX_AXES] {
        let mut samples = [0.0; MAX_AXES];
        for (i, (sensor, &x)) in self.sensors.iter_mut().zip(positions_m).enumerate() {
            let mut y = sensor.sample(x);
            if let Some(s) = self.stuck
                && usize::from(s.axis) == i
            {
                if cycle <= s.after_cycle {
                    self.held_m = Some(y);
                } else if let Some(h) = self.held_m {
                    y = h;
                }
            }
            samples[i] = y;
        }
        self.last_m = Some(samples);
        samples
    }

    /// Whether the readings go out as one `PACKED_READINGS` per SYNC (else as the TPDOs).
    pub(crate) fn packed(&self) -> bool {
        self.packed
    }

    /// Each axis's reading of one SYNC: the samples `samples_m` (m) with each axis's
    /// amplifier status, axis *i* at index *i*; every axis's sequence advances.
    pub(crate) fn take(
        &mut self,
        samples_m: &[f64; MAX_AXES],
        amplifiers: &[AmplifierStatus],
    ) -> Vec<AxisReading> {
        self.taken = true;
        let node = self.node;
        amplifiers
            .iter()
            .zip(samples_m)
            .zip(self.axis_seq.iter_mut())
            .map(|((amp, &y), seq)| {
                let reading = reading(node, amp, y, *seq);
                *seq = seq.wrapping_add(1);
                reading
            })
            .collect()
    }

    /// What an SDO upload of a sampled object reads: each axis's sample at the last SYNC (in
    /// any NMT state: a SYNC samples in pre-operational too) with the sequence of its last
    /// reading sent (0 before the first; a packed frame's readings count too) and its
    /// amplifier status now. Empty before the first SYNC (the dictionary's defaults answer
    /// then).
    pub(crate) fn latest(&self, amplifiers: &[AmplifierStatus]) -> Vec<AxisReading> {
        let Some(samples_m) = self.last_m else {
            return Vec::new();
        };
        amplifiers
            .iter()
            .zip(samples_m)
            .zip(&self.axis_seq)
            .map(|((amp, y), &next)| {
                let seq = if self.taken { next.wrapping_sub(1) } else { 0 };
                reading(self.node, amp, y, seq)
            })
            .collect()
    }

    /// The `PACKED_READINGS` of one SYNC's `readings`, with `applied_seq`; the packed
    /// stream's sequence advances.
    pub(crate) fn packed_message(&mut self, readings: &[AxisReading], applied_seq: u8) -> Message {
        let mut samples = [None; MAX_AXES];
        for r in readings {
            samples[usize::from(r.axis.get())] = Some(AxisSample {
                status: r.status(),
                position_m: r.position_m,
            });
        }
        let packed = Message::PackedReadings(PackedReadings {
            node: self.node,
            seq: self.packed_seq,
            applied_seq,
            samples,
        });
        self.packed_seq = self.packed_seq.wrapping_add(1);
        packed
    }

    /// Whether the drop injection drops the next reading (one seeded draw when it is on).
    pub(crate) fn dropped(&mut self) -> bool {
        self.drop_rate > 0.0 && self.drop_draws.next_f64() < self.drop_rate
    }
}

/// A sample as the wire carries it: the sensor's statusword bits (8 sensor valid, 13
/// over-range) and the position, m (0 when not finite, clamped to ±[`POSITION_MAX_M`] with
/// over-range).
fn wire_position(y_m: f64) -> (u16, f64) {
    if !y_m.is_finite() {
        (0, 0.0)
    } else if y_m.abs() > POSITION_MAX_M {
        (
            Statusword::SENSOR_VALID | Statusword::SENSOR_OVERRANGE,
            POSITION_MAX_M.copysign(y_m),
        )
    } else {
        (Statusword::SENSOR_VALID, y_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use can_driver::AxisIndex;
    use can_driver::protocol::AxisStatus;
    use models::sensor::SensorSpec;

    #[test]
    fn the_draws_are_splitmix64s_published_outputs() {
        // SplitMix64 seeded with 0 (Steele, Lea & Flood 2014; Vigna's reference
        // splitmix64.c) gives 0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F; a
        // draw is the top 53 bits over 2^53.
        let mut rng = SplitMix64(0);
        for word in [
            0xE220_A839_7B1D_CDAFu64,
            0x6E78_9E6A_A1B9_65F4,
            0x06C4_5D18_8009_454F,
        ] {
            assert_eq!(rng.next_f64(), (word >> 11) as f64 / (1u64 << 53) as f64);
        }
    }

    fn readings(packed: bool, faults: &FaultConfig) -> Readings {
        let sensors = (0..2)
            .map(|i| {
                let spec = SensorSpec {
                    noise_rms_m: 0.0,
                    quantum_m: 0.0,
                    delay_samples: 0,
                    seed: i,
                };
                Sensor::new(spec, 0.0).expect("sensor")
            })
            .collect();
        Readings::new(NodeId::new(1).expect("node"), sensors, packed, faults)
    }

    fn statuses() -> Vec<AmplifierStatus> {
        (0..2)
            .map(|i| AmplifierStatus {
                axis: AxisIndex::new(i).expect("axis"),
                // Operation enabled, at its target.
                statusword: 0x0637,
                applied_seq: 7,
            })
            .collect()
    }

    #[test]
    fn a_position_beyond_the_wire_range_is_clamped_and_flagged() {
        // Bit 8 sensor valid, bit 13 over-range.
        assert_eq!(wire_position(1e-6), (0x0100, 1e-6));
        let (bits, x) = wire_position(-1.0);
        assert_eq!(bits, 0x2100);
        assert_eq!(x, -(i32::MAX as f64) * 1e-12);
        assert_eq!(wire_position(f64::NAN), (0, 0.0));
    }

    #[test]
    fn the_stuck_sensor_repeats_its_last_fresh_sample() {
        let faults = FaultConfig {
            stuck_sensor: Some(StuckSensor {
                axis: 1,
                after_cycle: 1,
            }),
            ..FaultConfig::default()
        };
        let mut r = readings(false, &faults);
        assert_eq!(r.sample(0, &[1e-6, 2e-6])[..2], [1e-6, 2e-6]);
        assert_eq!(r.sample(1, &[1e-6, 3e-6])[..2], [1e-6, 3e-6]);
        assert_eq!(r.sample(2, &[4e-6, 5e-6])[..2], [4e-6, 3e-6]);
    }

    #[test]
    fn each_axis_reading_has_its_own_seq_and_a_packed_frame_one_for_all() {
        let mut single = readings(false, &FaultConfig::default());
        let samples = [1e-6, 2e-6, 0.0, 0.0, 0.0, 0.0];
        let _ = single.take(&samples, &statuses());
        let second = single.take(&samples, &statuses());
        let r = second[1];
        assert_eq!((r.seq, r.applied_seq, r.position_m), (1, 7, 2e-6));
        assert_eq!(r.statusword, Statusword(0x0737));
        assert_eq!(
            r.status().bits(),
            AxisStatus::SENSOR_VALID | AxisStatus::OUTPUT_ENABLED
        );
        let mut packed = readings(true, &FaultConfig::default());
        let taken = packed.take(&samples, &statuses());
        let m = packed.packed_message(&taken, 9);
        let Message::PackedReadings(p) = m else {
            panic!("{m:?}");
        };
        assert_eq!((p.seq, p.applied_seq), (0, 9));
        assert!(p.samples[1].is_some() && p.samples[2].is_none());
    }

    #[test]
    fn the_drop_injection_draws_only_when_on() {
        let mut off = readings(false, &FaultConfig::default());
        assert!(!off.dropped());
        let all = FaultConfig {
            drop_rate: 1.0,
            ..FaultConfig::default()
        };
        assert!(readings(false, &all).dropped());
    }
}
