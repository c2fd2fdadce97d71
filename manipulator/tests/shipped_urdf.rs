//! Every shipped stage passes `check_urdf` (liburdfdom-tools) and `urdf-rs`, and loads as a
//! planar stage. `check_urdf` is run when it is installed (`apt-get install liburdfdom-tools`);
//! set `FLEXSTAGE_REQUIRE_CHECK_URDF=1` to make its absence a failure (as in CI).

use manipulator::stage::PlanarStage;
use std::path::PathBuf;
use std::process::Command;

fn shipped_urdfs() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/stages");
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("models/stages exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "urdf"))
        .collect();
    out.sort();
    assert!(!out.is_empty(), "no URDF in {}", dir.display());
    out
}

#[test]
fn every_shipped_urdf_passes_urdf_rs_and_the_planar_loader() {
    for path in shipped_urdfs() {
        let text = std::fs::read_to_string(&path).expect("read");
        urdf_rs::read_from_string(&text).expect("urdf-rs accepts it");
        PlanarStage::from_urdf_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

#[test]
fn every_shipped_urdf_passes_check_urdf() {
    let required = std::env::var_os("FLEXSTAGE_REQUIRE_CHECK_URDF").is_some();
    for path in shipped_urdfs() {
        match Command::new("check_urdf").arg(&path).output() {
            Ok(out) => assert!(
                out.status.success(),
                "check_urdf {}: {}{}",
                path.display(),
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ),
            Err(e) if !required => {
                eprintln!("check_urdf not run ({e}); install liburdfdom-tools");
                return;
            }
            Err(e) => panic!("check_urdf is required but could not run: {e}"),
        }
    }
}
