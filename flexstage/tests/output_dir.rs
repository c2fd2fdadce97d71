//! `--out` is all-or-nothing (flexstage/src/output_dir.rs): the real `flexstage` binary
//! against a file, an unwritable path, foreign and earlier output directories, with and without
//! `--force`; and the controller runtime's pending directory when a run is dropped unfinished or
//! its `finish` fails.
//!
//! Every case uses its own temporary directory and checks the exit code, the key words of the
//! message, and that nothing was left behind: no `.partial-*` or `.old-*` directory, no half
//! output, and the previous contents untouched when refused.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use can_driver::{BusConfig, InProcessBus, ManualClock};
use flexstage::output_dir::{MARKER, OutputDir};
use flexstage::run_output::RunOutput;
use manipulator::planner::Plan;
use manipulator::runtime::{Controller, RuntimeConfig, prepare};
use manipulator::stage::{FLEXSTAGE_3PRR_URDF, PlanarStage};

const PLAN_FILES: [&str; 5] = [
    "axes.csv",
    "axes.png",
    "summary.json",
    "tool.csv",
    "tool_path.png",
];

/// A fresh, empty directory for one case, removed when dropped.
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!(
        "flexstage-output-dir-{}-{name}",
        std::process::id()
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).expect("create scratch dir");
    Scratch(d)
}

fn plan_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/plans/quintic_50um.toml")
}

/// Runs `flexstage ARGS` in `cwd`.
fn flexstage(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flexstage"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run flexstage")
}

/// `flexstage plan` of the short shipped plan at 2 kHz (well under a second in debug).
fn plan(cwd: &Path, out: &str, extra: &[&str]) -> Output {
    let p = plan_file();
    let mut args = vec![
        "plan",
        p.to_str().expect("utf-8 path"),
        "--rate",
        "2000",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    flexstage(cwd, &args)
}

/// `flexstage reproduce --law sampled --rate 2000` (well under a second in debug).
fn reproduce(cwd: &Path, out: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "reproduce",
        "--law",
        "sampled",
        "--rate",
        "2000",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    flexstage(cwd, &args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts the command succeeded.
fn assert_ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
}

/// Asserts the command failed with exit code 1 and a message holding every word; returns it.
fn assert_refused(o: &Output, words: &[&str]) -> String {
    let msg = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{msg}");
    for w in words {
        assert!(msg.contains(w), "{w:?} missing from: {msg}");
    }
    msg
}

/// Every file below `dir` with its contents (hidden ones included).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut m = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in fs::read_dir(&d).expect("read dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let bytes = fs::read(&p).expect("read file");
                m.insert(p.strip_prefix(dir).expect("below").to_path_buf(), bytes);
            }
        }
    }
    m
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Asserts no pending (`.partial-`) or moved-aside (`.old-`) directory is in `dir`.
fn assert_nothing_left(dir: &Path) {
    let left: Vec<String> = names(dir)
        .into_iter()
        .filter(|n| n.contains(".partial-") || n.contains(".old-"))
        .collect();
    assert!(
        left.is_empty(),
        "left behind in {}: {left:?}",
        dir.display()
    );
}

fn marker(dir: &Path) -> String {
    fs::read_to_string(dir.join(MARKER)).expect("marker")
}

#[test]
fn out_at_an_existing_file_is_refused_naming_it() {
    let root = scratch("file");
    fs::write(root.join("results"), "the user's file").expect("write");
    for force in [&[][..], &["--force"][..]] {
        let o = plan(&root, "results", force);
        assert_refused(&o, &["results", "is a file", "not a directory"]);
        assert_eq!(
            fs::read_to_string(root.join("results")).expect("read"),
            "the user's file"
        );
        assert_eq!(names(&root), ["results"]);
    }
}

#[test]
fn an_uncreatable_out_names_the_path() {
    // The finding: `--out /proc/x` said only "No such file or directory".
    if Path::new("/proc/self").exists() {
        let root = scratch("proc");
        let o = plan(&root, "/proc/x", &[]);
        assert_refused(
            &o,
            &["cannot create output directory /proc/x", "No such file"],
        );
        assert!(!Path::new("/proc/x").exists());
        assert!(
            !names(Path::new("/proc"))
                .iter()
                .any(|n| n.contains(".partial-")),
            "pending directory left in /proc"
        );
    }
    // The same anywhere: below a file.
    let root = scratch("below-file");
    fs::write(root.join("f"), "x").expect("write");
    let o = reproduce(&root, "f/out", &[]);
    assert_refused(
        &o,
        &[
            "cannot create output directory f/out",
            "a parent of it is a file",
        ],
    );
    assert_eq!(names(&root), ["f"]);
}

#[test]
fn a_path_through_a_symbolic_link_loop_is_refused_as_uninspectable() {
    // `loop` points at itself: looking at loop/out fails with "too many levels of symbolic
    // links", which is neither "nothing there" nor "a parent is a file".
    let root = scratch("link-loop");
    std::os::unix::fs::symlink("loop", root.join("loop")).expect("symlink");
    let o = plan(&root, "loop/out", &[]);
    let msg = assert_refused(&o, &["inspect loop/out"]);
    assert!(!msg.contains("a parent of it is a file"), "{msg}");
    assert_eq!(names(&root), ["loop"]);
}

#[test]
fn a_broken_symbolic_link_is_refused_as_such() {
    let root = scratch("broken-link");
    std::os::unix::fs::symlink("nowhere", root.join("out")).expect("symlink");
    for force in [&[][..], &["--force"][..]] {
        let o = plan(&root, "out", force);
        assert_refused(&o, &["out", "a broken symbolic link"]);
        assert_eq!(names(&root), ["out"]);
        assert!(
            fs::symlink_metadata(root.join("out"))
                .expect("link")
                .file_type()
                .is_symlink()
        );
    }
}

#[test]
fn out_through_a_symbolic_link_writes_into_its_target_and_keeps_the_link() {
    let root = scratch("link-to-output");
    assert_ok(&plan(&root, "real", &[]));
    fs::write(root.join("real/axes.csv"), "stale").expect("write");
    std::os::unix::fs::symlink("real", root.join("link")).expect("symlink");
    assert_ok(&plan(&root, "link", &[]));
    assert!(
        fs::symlink_metadata(root.join("link"))
            .expect("link")
            .file_type()
            .is_symlink(),
        "the link was replaced by a directory"
    );
    let axes = fs::read_to_string(root.join("real/axes.csv")).expect("read");
    assert!(
        axes.starts_with("t_s,"),
        "the target was not rewritten: {axes:.40}"
    );
    let mut n = names(&root);
    n.sort();
    assert_eq!(n, ["link", "real"]);
}

#[test]
fn a_marker_with_no_command_is_refused_as_an_unknown_commands_output() {
    let root = scratch("empty-marker");
    let out = root.join("out");
    fs::create_dir(&out).expect("mkdir");
    fs::write(out.join(MARKER), "\n").expect("write");
    fs::write(out.join("notes.txt"), "mine").expect("write");
    let before = snapshot(&out);
    let o = plan(&root, "out", &[]);
    assert_refused(&o, &["an unknown flexstage command", "--force"]);
    assert_eq!(snapshot(&out), before);
    assert_nothing_left(&root);
}

#[test]
fn a_rerun_replaces_the_directory_so_no_stale_file_survives() {
    // The finding: a stale sweep.json of an older run sat next to a new summary.json.
    let root = scratch("stale");
    let o = reproduce(&root, "r", &["--sweep", "1"]);
    assert_ok(&o);
    assert!(root.join("r/sweep.json").is_file());
    assert!(marker(&root.join("r")).contains("sweep.json"));
    let o = reproduce(&root, "r", &[]);
    assert_ok(&o);
    let dir = root.join("r");
    assert!(
        !dir.join("sweep.json").exists(),
        "stale sweep.json survived"
    );
    assert!(dir.join("summary.json").is_file());
    assert!(!marker(&dir).contains("sweep.json"));
    assert!(marker(&dir).starts_with("flexstage reproduce\n"));
    assert_eq!(names(&root), ["r"]);
}

#[test]
fn a_rerun_into_its_own_earlier_output_needs_no_force() {
    let root = scratch("rerun");
    assert_ok(&plan(&root, "p", &[]));
    let first = marker(&root.join("p"));
    assert_ok(&plan(&root, "p", &[]));
    let mut expected = vec![MARKER.to_string()];
    expected.extend(PLAN_FILES.map(String::from));
    assert_eq!(names(&root.join("p")), expected);
    assert_eq!(marker(&root.join("p")), first);
    assert!(first.starts_with("flexstage plan\n"));
    assert_eq!(names(&root), ["p"]);
}

#[test]
fn an_empty_directory_is_used() {
    let root = scratch("empty");
    fs::create_dir(root.join("p")).expect("mkdir");
    assert_ok(&plan(&root, "p", &[]));
    assert!(root.join("p/summary.json").is_file());
    assert_eq!(names(&root), ["p"]);
}

#[test]
fn a_directory_flexstage_did_not_write_is_refused_untouched() {
    let root = scratch("foreign");
    let dir = root.join("mine");
    fs::create_dir(&dir).expect("mkdir");
    fs::write(dir.join("notes.txt"), "keep me").expect("write");
    fs::write(dir.join("summary.json"), "{\"mine\": true}").expect("write");
    let before = snapshot(&dir);
    let o = plan(&root, "mine", &[]);
    assert_refused(
        &o,
        &[
            "refusing to write into mine",
            "not empty",
            "flexstage did not write it",
            "notes.txt",
            "use --force to replace its contents",
            "deleted",
        ],
    );
    assert_eq!(snapshot(&dir), before);
    assert_nothing_left(&root);
}

#[test]
fn force_replaces_the_contents_of_a_foreign_directory() {
    let root = scratch("force");
    let dir = root.join("mine");
    fs::create_dir_all(dir.join("sub")).expect("mkdir");
    fs::write(dir.join("notes.txt"), "old").expect("write");
    fs::write(dir.join("sub/data.bin"), "old").expect("write");
    assert_ok(&plan(&root, "mine", &["--force"]));
    let mut expected = vec![MARKER.to_string()];
    expected.extend(PLAN_FILES.map(String::from));
    assert_eq!(names(&dir), expected);
    assert!(marker(&dir).starts_with("flexstage plan\n"));
    assert_nothing_left(&root);
}

#[test]
fn another_commands_output_is_refused_without_force() {
    let root = scratch("other-command");
    assert_ok(&plan(&root, "out", &[]));
    let before = snapshot(&root.join("out"));
    let o = reproduce(&root, "out", &[]);
    assert_refused(
        &o,
        &[
            "refusing to write into out",
            "`flexstage plan`",
            "not of `flexstage reproduce`",
            "--force",
        ],
    );
    assert_eq!(snapshot(&root.join("out")), before);
    assert_nothing_left(&root);
    assert_ok(&reproduce(&root, "out", &["--force"]));
    assert!(marker(&root.join("out")).starts_with("flexstage reproduce\n"));
    assert!(!root.join("out/axes.csv").exists());
}

#[test]
fn a_file_added_to_an_earlier_output_is_not_deleted_without_force() {
    let root = scratch("added");
    assert_ok(&plan(&root, "p", &[]));
    fs::write(root.join("p/my_analysis.py"), "print(1)").expect("write");
    let before = snapshot(&root.join("p"));
    let o = plan(&root, "p", &[]);
    assert_refused(
        &o,
        &["files flexstage did not write", "my_analysis.py", "--force"],
    );
    assert_eq!(snapshot(&root.join("p")), before);
    assert_nothing_left(&root);
}

#[test]
fn the_current_directory_is_never_replaced() {
    let root = scratch("cwd");
    fs::write(root.join("notes.txt"), "keep").expect("write");
    let before = snapshot(&root);
    let o = plan(&root, ".", &["--force"]);
    assert_refused(&o, &["current directory"]);
    assert_eq!(snapshot(&root), before);
}

#[test]
fn out_is_refused_before_any_work_or_motion() {
    let root = scratch("order");
    fs::write(root.join("f"), "x").expect("write");
    let p = plan_file();
    let p = p.to_str().expect("utf-8 path");
    // `run`: before the preflight and before the interface is opened (it does not exist).
    let o = flexstage(&root, &["run", "--iface", "nosuchcan0", p, "--out", "f"]);
    let msg = assert_refused(&o, &["f is a file"]);
    assert!(!msg.contains("nosuchcan0"), "{msg}");
    assert!(!String::from_utf8_lossy(&o.stdout).contains("preflight"));
    // `demo`: before planning and simulating (which take seconds in debug).
    let o = flexstage(&root, &["demo", "--out", "f"]);
    assert_refused(&o, &["f is a file"]);
    // `plan`: before reading the plan.
    let o = flexstage(&root, &["plan", "missing.toml", "--out", "f"]);
    let msg = assert_refused(&o, &["f is a file"]);
    assert!(!msg.contains("missing.toml"), "{msg}");
    assert_eq!(names(&root), ["f"]);
}

#[test]
fn every_command_with_out_has_force() {
    let root = scratch("help");
    for cmd in ["plan", "reproduce", "run", "demo"] {
        let o = flexstage(&root, &[cmd, "--help"]);
        assert_ok(&o);
        let help = String::from_utf8_lossy(&o.stdout);
        assert!(
            help.contains("--out") && help.contains("--force"),
            "{cmd}: {help}"
        );
    }
}

/// A controller for the shipped 50 µm plan over an in-process bus (no node), recording into
/// `out` (pending until committed).
fn controller(out: &OutputDir) -> (Controller<can_driver::BusEndpoint>, RunOutput) {
    let stage = PlanarStage::from_urdf_str(FLEXSTAGE_3PRR_URDF).expect("stage");
    let plan = Plan::from_file(&plan_file()).expect("plan");
    let config = RuntimeConfig {
        log_iface: "inproc0".into(),
        ..RuntimeConfig::default()
    };
    let prep = prepare(&plan, &stage, &config).expect("prepare");
    let bus = InProcessBus::new(BusConfig::default(), ManualClock::new()).expect("bus");
    let (output, streams) = RunOutput::open(out).expect("begin");
    (
        Controller::new(prep, bus.endpoint(), streams).expect("controller"),
        output,
    )
}

/// Ends the run and commits its output directory, as `flexstage run` does.
fn finish(
    (ctl, output): (Controller<can_driver::BusEndpoint>, RunOutput),
) -> anyhow::Result<manipulator::runtime::RunSummary> {
    let record = ctl.finish()?;
    output.commit(&record)?;
    Ok(record.summary)
}

/// The pending directories in `dir`.
fn pending_dirs(dir: &Path) -> Vec<String> {
    names(dir)
        .into_iter()
        .filter(|n| n.contains(".partial-"))
        .collect()
}

#[test]
fn the_runtime_replaces_its_output_and_removes_the_pending_directory_on_every_error() {
    let root = scratch("runtime");
    let path = root.join("run");
    // An earlier output of `run`.
    let out = OutputDir::check(&path, "run", false).expect("check");
    let summary = finish(controller(&out)).expect("finish");
    assert!(!summary.completed);
    let earlier = snapshot(&path);
    for f in [
        "summary.json",
        "trace.csv",
        "candump.log",
        "tool_path.png",
        "axis_error.png",
    ] {
        assert!(earlier.contains_key(Path::new(f)), "{f} missing");
    }

    // A run that ends in an error (dropped unfinished, as `?` in the run loop does): its
    // pending directory goes, the earlier output stays.
    let ctl = controller(&OutputDir::check(&path, "run", false).expect("check"));
    assert_eq!(pending_dirs(&root).len(), 1, "the record is pending");
    drop(ctl);
    assert!(pending_dirs(&root).is_empty());
    assert_eq!(snapshot(&path), earlier);

    // `finish` refused: --out became a file while the run was going on.
    let ctl = controller(&OutputDir::check(&path, "run", false).expect("check"));
    fs::remove_dir_all(&path).expect("rm");
    fs::write(&path, "now a file").expect("write");
    let err = finish(ctl).expect_err("refused at finish");
    assert!(format!("{err:#}").contains("is a file"), "{err:#}");
    assert_eq!(fs::read_to_string(&path).expect("read"), "now a file");
    assert_eq!(names(&root), ["run"]);

    // A finished run replaces an earlier output as a whole.
    fs::remove_file(&path).expect("rm");
    let out = OutputDir::check(&path, "run", false).expect("check");
    finish(controller(&out)).expect("first");
    fs::write(path.join("stale.txt"), "from before").expect("write");
    let out = OutputDir::check(&path, "run", true).expect("force");
    finish(controller(&out)).expect("second");
    assert!(!path.join("stale.txt").exists());
    assert!(path.join("summary.json").is_file());
    assert_eq!(names(&root), ["run"]);
}
