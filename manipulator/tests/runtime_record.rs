//! The recorder's pieces against independent truth: statistics, latency percentiles, the
//! plot decimator and the candump format.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use can_driver::{CanId, Frame};
use manipulator::runtime::record::{CandumpLog, parse_candump_line};
use manipulator::runtime::stats::{Decimator, ErrorStat, LatencyHistogram};

#[test]
fn error_stat_max_and_rms() {
    let mut s = ErrorStat::default();
    for (k, e) in [3.0, -4.0, 0.0, f64::NAN].into_iter().enumerate() {
        s.add(e, k as f64);
    }
    assert_eq!(s.count, 3);
    assert_eq!(s.max_abs(), Some(4.0));
    assert_eq!(s.max_at_s(), Some(1.0));
    assert!((s.rms().unwrap() - (25.0f64 / 3.0).sqrt()).abs() < 1e-15);
}

#[test]
fn latency_percentiles_of_a_uniform_distribution() {
    let mut h = LatencyHistogram::default();
    // 1..=1000 µs, each once: p50 = 500 µs, p99 = 990 µs, max 1000 µs.
    for us in 1..=1000u64 {
        h.add(Duration::from_micros(us) - Duration::from_nanos(500));
    }
    assert!(
        (h.quantile_s(0.5) - 500e-6).abs() < 1.01e-6,
        "{}",
        h.quantile_s(0.5)
    );
    assert!(
        (h.quantile_s(0.99) - 990e-6).abs() < 1.01e-6,
        "{}",
        h.quantile_s(0.99)
    );
    assert!((h.max_s() - 999.5e-6).abs() < 1e-12);
    // Past the bins, the maximum is exact.
    h.add(Duration::from_millis(50));
    assert_eq!(h.quantile_s(1.0), 0.05);
    // All-zero latencies (simulated time, bus latency 0) report 0.
    let mut z = LatencyHistogram::default();
    z.add(Duration::ZERO);
    assert_eq!(z.quantile_s(0.99), 0.0);
}

#[test]
fn decimator_keeps_a_bounded_evenly_spaced_subset() {
    let mut d = Decimator::new(100);
    for i in 0..10_000 {
        d.push(f64::from(i), 0.0);
    }
    let p = d.points();
    assert!(p.len() <= 100 && p.len() >= 50, "{}", p.len());
    assert_eq!(p[0].0, 0.0);
    let step = p[1].0 - p[0].0;
    assert!(p.windows(2).all(|w| w[1].0 - w[0].0 == step));
    assert!(p.last().unwrap().0 > 9_000.0);
}

#[test]
fn candump_lines_round_trip_classical_fd_and_extended() {
    let frames = [
        Frame::new(CanId::standard(0x080).unwrap(), &[1, 0, 0, 0]).unwrap(),
        Frame::new(CanId::standard(0x201).unwrap(), &[]).unwrap(),
        Frame::new(CanId::extended(0x1234_5678).unwrap(), &[0xDE, 0xAD]).unwrap(),
        Frame::new_fd(CanId::standard(0x281).unwrap(), &[7u8; 48], true).unwrap(),
        Frame::new_fd(CanId::standard(0x301).unwrap(), &[9u8; 32], false).unwrap(),
    ];
    let mut log = CandumpLog::new(Vec::new(), "vcan0");
    for (i, f) in frames.iter().enumerate() {
        log.log(Duration::from_micros(1_500_000 + i as u64), f)
            .unwrap();
    }
    let text = String::from_utf8(log.into_inner().unwrap()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // The exact candump -l text of the first and the FD frames.
    assert_eq!(lines[0], "(1.500000) vcan0 080#01000000");
    assert_eq!(lines[1], "(1.500001) vcan0 201#");
    assert_eq!(lines[2], "(1.500002) vcan0 12345678#DEAD");
    assert!(lines[3].starts_with("(1.500003) vcan0 281##1070707"));
    assert!(lines[4].starts_with("(1.500004) vcan0 301##0090909"));
    for (line, f) in lines.iter().zip(&frames) {
        let (_, iface, back) = parse_candump_line(line).unwrap();
        assert_eq!(iface, "vcan0");
        assert_eq!(&back, f);
    }
    assert!(parse_candump_line("not a line").is_none());
}
