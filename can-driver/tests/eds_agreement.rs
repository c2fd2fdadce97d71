//! The EDS, the object dictionary it is generated from, and a second reader agree.
//!
//! - The committed `can-driver/flexstage.eds` is exactly what the dictionary of three axes
//!   generates (regenerate with `FLEXSTAGE_WRITE_EDS=1 cargo test -p can-driver --test
//!   eds_agreement`).
//! - python-canopen (PyPI `canopen`), a CANopen stack we did not write, reads the EDS of every
//!   axis count 1 ..= 6 and finds every entry with the dictionary's name, type, access, PDO
//!   mapping, default (node id resolved) and limits, and no other entry. Skipped when python3
//!   cannot import canopen, unless `FLEXSTAGE_REQUIRE_CANOPEN=1` (as in CI).

use std::path::{Path, PathBuf};
use std::process::Command;

use can_driver::dictionary::{Access, DataType, Dictionary, PdoMapping, Value, eds};

fn committed_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(eds::file_name(3))
}

#[test]
fn the_committed_eds_is_the_generated_one() {
    let generated = eds::write(&Dictionary::node(3).expect("three axes"));
    let path = committed_path();
    if std::env::var("FLEXSTAGE_WRITE_EDS").as_deref() == Ok("1") {
        std::fs::write(&path, &generated).expect("write the EDS");
    }
    let committed = std::fs::read_to_string(&path).expect("read can-driver/flexstage.eds");
    assert!(
        committed == generated,
        "{} differs from the dictionary; regenerate with FLEXSTAGE_WRITE_EDS=1 cargo test -p can-driver --test eds_agreement",
        path.display()
    );
}

fn has_canopen() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import canopen"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        assert!(
            std::env::var("FLEXSTAGE_REQUIRE_CANOPEN").as_deref() != Ok("1"),
            "FLEXSTAGE_REQUIRE_CANOPEN=1 but python3 cannot import canopen"
        );
        println!("skipped: python-canopen not installed (pip install canopen)");
    }
    ok
}

/// One line of `eds_listing.py`, as the dictionary says it must read.
fn expected_line(index: u16, e: &can_driver::dictionary::Entry, node_id: u8) -> Vec<String> {
    let access = match (e.access, e.pdo) {
        (Access::Const, _) => "const",
        (Access::ReadOnly, _) => "ro",
        (Access::ReadWrite, PdoMapping::Receive) => "rww",
        (Access::ReadWrite, PdoMapping::Transmit) => "rwr",
        (Access::ReadWrite, PdoMapping::No) => "rw",
    };
    let default = match e.default.resolve(node_id) {
        Value::Integer(i) => i.to_string(),
        Value::Real(r) => format!("real:{r}"),
        Value::Text(s) => s,
        Value::NodeIdPlus(_) => unreachable!("resolved"),
    };
    let limit = |l: Option<i64>| l.map_or("-".to_string(), |v| v.to_string());
    vec![
        format!("0x{index:04X}:{:02X}", e.sub),
        e.name.clone(),
        format!("0x{:04X}", e.data_type.code()),
        access.to_string(),
        u8::from(e.pdo != PdoMapping::No).to_string(),
        default,
        limit(e.low),
        limit(e.high),
    ]
}

/// python-canopen prints a REAL64 default as Python's float repr; compare the numbers.
fn normalise(mut fields: Vec<String>, data_type: Option<DataType>) -> Vec<String> {
    if data_type == Some(DataType::Real64) {
        let r: f64 = fields[5].parse().expect("python printed a float");
        fields[5] = format!("real:{r}");
    }
    fields
}

#[test]
fn python_canopen_reads_every_entry_of_every_axis_count() {
    if !has_canopen() {
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/canopen/eds_listing.py");
    let dir = std::env::temp_dir().join(format!("flexstage-eds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let node_id = 5u8;
    let mut checked = 0usize;
    for axes in 1..=6 {
        let d = Dictionary::node(axes).expect("axes");
        let path = dir.join(eds::file_name(axes));
        std::fs::write(&path, eds::write(&d)).expect("write EDS");
        let out = Command::new("python3")
            .arg(&script)
            .arg(&path)
            .arg(node_id.to_string())
            .output()
            .expect("run python3");
        assert!(
            out.status.success(),
            "python-canopen failed on {axes} axes: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8(out.stdout).expect("utf-8");
        let mut lines: Vec<Vec<String>> = text
            .lines()
            .map(|l| l.split('\t').map(str::to_string).collect())
            .collect();
        let device = lines.pop().expect("device line");
        let id = d.identity();
        assert_eq!(
            device,
            [
                "device".to_string(),
                id.device_name.to_string(),
                id.product_code.to_string(),
                id.revision.to_string(),
                axes.to_string(),
                axes.to_string()
            ]
        );
        let expected: Vec<Vec<String>> = d
            .objects()
            .iter()
            .flat_map(|o| o.entries.iter().map(|e| expected_line(o.index, e, node_id)))
            .collect();
        assert_eq!(lines.len(), expected.len(), "{axes} axes: entry count");
        for (got, want) in lines.into_iter().zip(&expected) {
            let index = u16::from_str_radix(&want[0][2..6], 16).expect("hex index");
            let sub = u8::from_str_radix(&want[0][7..9], 16).expect("hex sub");
            let t = d.entry(index, sub).map(|e| e.data_type);
            assert_eq!(&normalise(got, t), want, "{axes} axes");
            checked += 1;
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    // By hand: 31 communication entries (0x1029's two and 0x1019 among them) and 3 node-wide
    // ones, and per axis 26 of its two PDOs and 54 drive and manufacturer entries:
    // 34 + 80·axes, 1884 over 1..=6 axes.
    println!("python-canopen read {checked} entries of 6 EDS files");
    assert_eq!(checked, 1884);
}
