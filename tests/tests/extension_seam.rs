//! A new method is one file plus one registration line (docs/extending.md §A new method), proved
//! on the worked example `focal-pull` (agents/src/methods/focal_pull.rs): its names appear in
//! no other product code than its registry line, yet it is listed by `omrl methods`, trains on the `ci`
//! profile, reads its own profile section, and its loss reaches the records, `progress.csv` and
//! `omrl report`. If adding it ever needs a second place, the first test fails.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Every name the example introduces.
const NAMES: &[&str] =
    &["focal-pull", "focal_pull", "FocalPull", "PullConfig", "pull_weight", "pull_loss", "Pull Loss"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn code_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            if !["target", "snapshots"].contains(&name.as_str()) {
                code_files(&p, out);
            }
        } else if name.ends_with(".rs") || name.ends_with(".toml") {
            out.push(p);
        }
    }
}

#[test]
fn the_worked_example_is_one_file_and_one_registry_line() {
    let root = root();
    let own = root.join("agents/src/methods/focal_pull.rs");
    let mut files = Vec::new();
    // The product's code and profiles, and the test helpers; integration tests may use the
    // example as any user's method.
    for dir in ["agents/src", "benchmark/src", "benchmark/profiles", "sim/src", "kernels/src", "tests/src"] {
        code_files(&root.join(dir), &mut files);
    }
    let mut uses = Vec::new();
    for f in files.iter().filter(|f| **f != own) {
        for (n, line) in fs::read_to_string(f).unwrap().lines().enumerate() {
            let code = line.split("//").next().unwrap();
            if NAMES.iter().any(|name| code.contains(name)) {
                uses.push(format!("{}:{}: {}", f.strip_prefix(&root).unwrap().display(), n + 1, line.trim()));
            }
        }
    }
    let registry_line =
        |u: &String| u.starts_with("agents/src/methods/mod.rs:") && u.ends_with(": focal_pull: SPEC;");
    assert!(
        uses.len() == 1 && registry_line(&uses[0]),
        "the example's names outside its file:\n{}",
        uses.join("\n")
    );
    assert!(own.is_file());
}

fn omrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(args).output().expect("omrl runs")
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn the_worked_example_is_listed_trains_and_is_reported() {
    let listed = ok(&omrl(&["methods"]));
    let line = listed.lines().find(|l| l.starts_with("| focal-pull |")).unwrap_or_else(|| panic!("{listed}"));
    assert!(line.contains("Worked example") && line.contains("| csro, pull | Z Loss, Pull Loss |"), "{line}");
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    omrl_tests::ci_store(&store, "point-robot");
    // Its section in a profile: weight 0 switches the term off (logged as 0).
    let ci = include_str!("../../benchmark/profiles/ci.toml");
    let profile = dir.path().join("no-pull.toml");
    fs::write(&profile, format!("{ci}\n[train.point.pull]\npull_weight = 0.0\n")).unwrap();
    let train = |out: &Path, profile: &str| {
        let args =
            ["train", "--data", store.to_str().unwrap(), "--method", "focal-pull", "--profile", profile];
        ok(&omrl(&[&args[..], &["--quiet", "--out", out.to_str().unwrap()]].concat()));
        fs::read_to_string(out.join("progress.csv")).unwrap()
    };
    let (pulled, off) = (dir.path().join("pulled"), dir.path().join("off"));
    let csv = train(&pulled, "ci");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column =
        |name: &str| header.iter().position(|c| *c == name).unwrap_or_else(|| panic!("{name}: {header:?}"));
    let (pull, z) = (column("Pull Loss"), column("Z Loss"));
    assert!(!header.contains(&"Club Loss"), "FOCAL's switches: no CLUB");
    let first_row: Vec<f64> =
        csv.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
    assert!(first_row[pull] > 0.0 && first_row[z].is_finite(), "{first_row:?}");
    let run: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(pulled.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["config"]["pull"]["pull_weight"], 1.0);
    let off_csv = train(&off, profile.to_str().unwrap());
    assert_eq!(off_csv.lines().nth(1).unwrap().split(',').nth(pull), Some("0"), "{off_csv}");
    ok(&omrl(&["report", pulled.to_str().unwrap()]));
    let report = fs::read_to_string(pulled.join("report.md")).unwrap();
    assert!(report.contains("focal-pull") && report.contains("Pull Loss"), "{report}");
}
