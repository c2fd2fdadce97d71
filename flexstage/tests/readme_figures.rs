//! The README's figures and quoted messages come from the program: each test runs the command
//! the README names, formats the figure as the README writes it, and requires the README to
//! contain exactly that text (and, for a quoted message, the program to print it). A figure
//! that drifts fails here; the failure prints the line the README should hold.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_flexstage");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn readme() -> String {
    std::fs::read_to_string(root().join("README.md")).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexstage-readme-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the binary from the repository root; returns (exit code, stdout + stderr).
fn flexstage(args: &[&str]) -> (i32, String) {
    flexstage_in(&root(), args)
}

/// Runs the binary in `dir`; returns (exit code, stdout + stderr).
fn flexstage_in(dir: &Path, args: &[&str]) -> (i32, String) {
    let o = Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().unwrap_or(-1), text)
}

/// Runs `flexstage demo ARGS --out DIR` and returns its summary.json.
fn demo(dir: &Path, name: &str, args: &[&str]) -> serde_json::Value {
    let out = dir.join(name);
    let mut all = vec!["demo"];
    all.extend_from_slice(args);
    let out_s = out.to_string_lossy().into_owned();
    all.extend(["--out", &out_s]);
    let (code, text) = flexstage(&all);
    assert_eq!(code, 0, "demo {args:?}: {text}");
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn nm(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap() * 1e9
}

/// Collapses every run of whitespace into one space, so README line wraps do not matter.
fn flat(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn assert_readme_has(lines: &[String]) {
    let text = flat(&readme());
    let missing: Vec<&String> = lines.iter().filter(|l| !text.contains(&flat(l))).collect();
    assert!(
        missing.is_empty(),
        "README.md lacks (the program's figures now):\n{}",
        missing
            .iter()
            .map(|l| l.as_str())
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn the_demo_table_is_what_demo_measures() {
    let dir = scratch("table");
    let mut lines = Vec::new();
    for (file, label) in [
        ("quintic_50um.toml", "`quintic_50um.toml` (default)"),
        ("circle_20um_rotation.toml", "`circle_20um_rotation.toml`"),
        ("raster_40um.toml", "`raster_40um.toml`"),
    ] {
        let plan = format!("models/plans/{file}");
        let s = demo(&dir, file, &["--plan", &plan]);
        assert_eq!(s["stop_reason"], "completed");
        lines.push(format!(
            "| {label} | {:.1} nm | {:.2} nm | {:.1} nm ({}) |",
            nm(&s["tool_moving_max_abs_error_m"]),
            nm(&s["tool_rest_max_abs_error_m"]),
            nm(&s["tool_max_abs_error_m"]),
            s["tool_max_error_phase"].as_str().unwrap()
        ));
    }
    assert_readme_has(&lines);
}

/// The simulated stage's URDF with its PEA constants scaled: k by `k`, b and m by `bm`.
fn corner_urdf(dir: &Path, name: &str, k: f64, bm: f64) -> String {
    let urdf = std::fs::read_to_string(root().join("models/stages/flexstage_3prr.urdf")).unwrap();
    let text = urdf
        .replace(
            "k_v_per_m=\"5.0e5\"",
            &format!("k_v_per_m=\"{:e}\"", 5.0e5 * k),
        )
        .replace(
            "b_v_s_per_m=\"20\"",
            &format!("b_v_s_per_m=\"{}\"", 20.0 * bm),
        )
        .replace(
            "m_v_s2_per_m=\"5.0e-4\"",
            &format!("m_v_s2_per_m=\"{:e}\"", 5.0e-4 * bm),
        );
    assert_ne!(text, urdf);
    let path = dir.join(format!("{name}.urdf"));
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

/// The model-error sentences: the simulated stage's PEA constants at the four corners of
/// k ± 20 %, b and m ± 30 % (the controller keeps the nominal URDF); a 1.5× stronger Bouc-Wen
/// loop on the nominal stage; and both at once on the softest corner, which takes the plant
/// outside the hysteresis bound the law is checked for, and must stop safely.
#[test]
fn the_model_error_figures_are_what_demo_measures() {
    let dir = scratch("model-error");
    let config = dir.join("bouc_wen_1p5.toml");
    std::fs::write(
        &config,
        "[physics.hysteresis]\nmodel = \"bouc-wen\"\na_v_per_m = 4.5e5\nbeta_per_m = 3e4\n\
         gamma_per_m = 1e4\n",
    )
    .unwrap();
    let config = config.to_string_lossy().into_owned();
    let (mut moving, mut rest) = ((f64::INFINITY, 0.0f64), 0.0f64);
    for (i, (k, bm)) in [(0.8, 0.7), (1.2, 1.3), (0.8, 1.3), (1.2, 0.7)]
        .into_iter()
        .enumerate()
    {
        let path = corner_urdf(&dir, &format!("corner{i}"), k, bm);
        let s = demo(&dir, &format!("c{i}"), &["--sim-stage", &path]);
        assert_eq!(s["stop_reason"], "completed");
        let m = nm(&s["tool_moving_max_abs_error_m"]);
        moving = (moving.0.min(m), moving.1.max(m));
        rest = rest.max(nm(&s["tool_rest_max_abs_error_m"]));
    }
    let s = demo(&dir, "bw", &["--stage-config", &config]);
    assert_eq!(s["stop_reason"], "completed");
    let bw = (
        nm(&s["tool_moving_max_abs_error_m"]),
        nm(&s["tool_rest_max_abs_error_m"]),
    );
    // Both at once: the run stops on the tracking limit, before any damage, and says so.
    let soft = corner_urdf(&dir, "soft", 0.8, 0.7);
    let out = dir.join("both").to_string_lossy().into_owned();
    let (code, text) = flexstage(&[
        "demo",
        "--sim-stage",
        &soft,
        "--stage-config",
        &config,
        "--out",
        &out,
    ]);
    assert_ne!(code, 0, "{text}");
    assert!(text.contains("tracking error"), "{text}");
    assert_readme_has(&[
        format!(
            "completes with {:.0}–{:.0} nm moving and ≤ {:.2} nm at rest",
            moving.0, moving.1, rest
        ),
        format!(
            "a 1.5× stronger Bouc-Wen loop in `--stage-config` gives {:.1} nm / {:.2} nm",
            bw.0, bw.1
        ),
    ]);
}

/// "The check accepts these from 1.75 kHz": refused at 1.7 kHz by the stability check,
/// accepted at 1.75 kHz; the packed CAN FD layout at 5 Mbit/s fits up to the bus-load figure.
#[test]
fn the_rate_range_of_the_defaults_is_what_the_preflight_does() {
    let dir = scratch("rates");
    let out = dir.join("r1700").to_string_lossy().into_owned();
    let (code, text) = flexstage(&["demo", "--rate", "1700", "--out", &out]);
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("spectral radius"), "{text}");
    demo(&dir, "r1750", &["--rate", "1750"]);
    let (code, text) = flexstage(&[
        "bus-load",
        "--axes",
        "3",
        "--rate",
        "2000",
        "--bitrate",
        "1000000",
        "--fd-data-bitrate",
        "5000000",
    ]);
    assert_eq!(code, 0, "{text}");
    let fd_max = max_rate(&text);
    let (code, text) = flexstage(&[
        "bus-load",
        "--axes",
        "3",
        "--rate",
        "1000",
        "--bitrate",
        "1000000",
    ]);
    assert_eq!(code, 0, "{text}");
    let classical_max = max_rate(&text);
    // Above the bus's figure demo refuses the load, and a faster bus named with --bitrate /
    // --fd-data-bitrate lets it through to the next check.
    let (code, text) = flexstage(&["demo", "--rate", "3500", "--out", &out]);
    assert_eq!(code, 1, "{text}");
    assert!(
        text.contains("bus load") && text.contains("3371.5 Hz"),
        "{text}"
    );
    let (code, text) = flexstage(&[
        "demo",
        "--rate",
        "3500",
        "--bitrate",
        "2000000",
        "--fd-data-bitrate",
        "8000000",
        "--out",
        &out,
    ]);
    assert!(!text.contains("bus load"), "{code}: {text}");
    assert_readme_has(&[
        format!(
            "The stability check accepts these from 1.75 kHz (at 1.7 kHz a vertex of the box \
             has a spectral radius above 1); the packed CAN FD layout at 1 / 5 Mbit/s fits up \
             to {fd_max:.0} Hz"
        ),
        format!("three axes of classical CAN at 1 Mbit/s fit up to {classical_max:.0} Hz"),
    ]);
}

fn max_rate(bus_load: &str) -> f64 {
    let tail = bus_load.split("max rate ").nth(1).unwrap();
    tail.split(" Hz").next().unwrap().parse().unwrap()
}

/// A quoted message is printed by the program as quoted, and the README holds the quote.
fn quoted(args: &[&str], exit: i32, quote: &str) {
    quoted_in(&root(), args, exit, quote);
}

fn quoted_in(dir: &Path, args: &[&str], exit: i32, quote: &str) {
    let (code, text) = flexstage_in(dir, args);
    assert_eq!(code, exit, "{args:?}: {text}");
    for piece in quote.split('…') {
        assert!(
            text.contains(piece.trim()),
            "{args:?} no longer prints {piece:?}:\n{text}"
        );
    }
    assert_readme_has(&[quote.to_string()]);
}

#[test]
fn the_quoted_refusals_are_what_the_program_prints() {
    let dir = scratch("quotes");
    let out = |n: &str| dir.join(n).to_string_lossy().into_owned();
    quoted(
        &[
            "plan",
            "tests/fixtures/too_fast_quintic.toml",
            "--out",
            &out("p"),
        ],
        1,
        "velocity limit of `act_1` exceeded from t = 0.1198 ms (segment 1, quintic): \
         -46.88 mm/s at t = 0.2000 ms, outside ±33.00 mm/s",
    );
    quoted(
        &[
            "reproduce",
            "--law",
            "zoh",
            "--rate",
            "10000",
            "--out",
            &out("z"),
        ],
        1,
        "sigma-loop condition T*(ks + d/Delta)/m_hat < 2 fails: T*(ks + d/Delta)/m_hat = 158.2459 \
         (T = 1e-4 s, ks = 500, d/Delta = 132.9834, m_hat = 4e-4); the rate would have to be at \
         least 7.9123e5 Hz",
    );

    // The files the README's examples name, made from the shipped ones by one change each, in
    // a scratch directory so the messages read `s.urdf` and `s.toml` as quoted.
    let urdf = std::fs::read_to_string(root().join("models/stages/flexstage_3prr.urdf")).unwrap();
    let first_k = |value: &str| urdf.replacen("k_v_per_m=\"5.0e5\"", value, 1);
    std::fs::write(dir.join("s.urdf"), first_k("k_v_per_m=\"-8.0e5\"")).unwrap();
    quoted_in(
        &dir,
        &["demo", "--sim-stage", "s.urdf", "--out", "d1"],
        1,
        "--sim-stage: s.urdf:28:84: <flexstage:actuator (joint `act_1`)> attribute `k_v_per_m` = \
         `-8.0e5`: must be > 0",
    );
    std::fs::write(dir.join("s.urdf"), first_k("k_v_per_m=\"8.0e5\"")).unwrap();
    quoted_in(
        &dir,
        &["demo", "--sim-stage", "s.urdf", "--strict", "--out", "d2"],
        1,
        "--sim-stage s.urdf:28:84: axis `act_1` k_v_per_m: k = 800000 V/m differs from its \
         estimate 500000 V/m by 300000 V/m, beyond the bound δk = 150000 V/m of (12) by 150000 V/m",
    );
    let scenario = std::fs::read_to_string(root().join("models/scenarios/liaw2005.toml")).unwrap();
    let alpha = scenario.replace("alpha_per_s = -1.0", "alpha_per_s = 2");
    assert_ne!(alpha, scenario);
    std::fs::write(dir.join("s.toml"), alpha).unwrap();
    quoted_in(
        &dir,
        &["reproduce", "--scenario", "s.toml", "--out", "r1"],
        1,
        "scenario s.toml:34: law.target.alpha_per_s = 2 /s must be < 0 (the pole of the \
         compensator (14); Δ of (30) needs α < 0)",
    );
    let swapped = scenario
        .replacen("m = 5e-4", "m = @", 1)
        .replacen("k = 5e5", "k = 5e-4", 1)
        .replacen("m = @", "m = 5e5", 1);
    std::fs::write(dir.join("s.toml"), swapped).unwrap();
    quoted_in(
        &dir,
        &[
            "reproduce",
            "--scenario",
            "s.toml",
            "--strict",
            "--out",
            "r2",
        ],
        1,
        "scenario s.toml:7: plant.m (estimate law.estimate.m, bound law.bounds.dm): m = 500000 \
         V·s²/m differs from its estimate 4e-4 V·s²/m by 500000 V·s²/m, beyond the bound δm = \
         2e-4 V·s²/m of (12) by 500000 V·s²/m",
    );
    quoted(
        &[
            "reproduce",
            "--law",
            "sampled",
            "--rate",
            "-5",
            "--out",
            &out("n"),
        ],
        2,
        "--rate -5 must be a finite number > 0",
    );
    // Nothing was written by any refusal.
    for d in ["d1", "d2", "r1", "r2", "p", "z", "n"] {
        assert!(!dir.join(d).exists(), "{d} was written");
    }
}
