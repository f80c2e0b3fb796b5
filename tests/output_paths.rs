//! Unusable output paths are refused at once, before any fill, with the path and the reason:
//! a read-only directory, a path that is a file, a path under a file; for simulate's --out,
//! --record and --record-bag, study's --out, and the node's --record and --record-bag.

mod common;

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Far below a fill (minutes): the check comes before it.
const AT_ONCE: Duration = Duration::from_secs(3);

/// [`common::scratch::scratch`], once the read-only directories a previous run left are
/// writable again (or they would stay).
fn scratch(name: &str) -> PathBuf {
    let old = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    if old.exists() {
        make_writable(&old);
    }
    let dir = common::scratch::scratch(name);
    // Others (the unprivileged user of read_only_dir) must reach into it.
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    dir
}

fn make_writable(dir: &Path) {
    for entry in walk(dir) {
        if entry.is_dir() {
            let _ = std::fs::set_permissions(&entry, std::fs::Permissions::from_mode(0o755));
        }
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut all = vec![dir.to_path_buf()];
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.path().is_dir() {
                all.extend(walk(&e.path()));
            }
        }
    }
    all
}

/// A file in the way.
fn a_file(dir: &Path) -> PathBuf {
    let file = dir.join("plain.txt");
    std::fs::write(&file, "not a directory").unwrap();
    file
}

/// A directory no one but root may write in.
fn read_only_dir(dir: &Path) -> PathBuf {
    let ro = dir.join("read-only");
    std::fs::create_dir_all(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    ro
}

/// The command, as an unprivileged user when the tests run as root (for whom mode 0555 does
/// not stop writes).
fn silo_dem(dir: &Path) -> Command {
    let exe = env!("CARGO_BIN_EXE_silo-dem");
    let root = std::fs::metadata(dir).unwrap().uid() == 0;
    let mut cmd = if root {
        let mut c = Command::new("setpriv");
        c.args([
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "--",
            exe,
        ]);
        c
    } else {
        Command::new(exe)
    };
    cmd.current_dir(dir).env("RUST_BACKTRACE", "0");
    cmd
}

/// Runs `args`, which must fail at once with every part of `expect` in its error output.
fn refused(dir: &Path, args: &[&str], expect: &[&str]) {
    let start = Instant::now();
    let out = silo_dem(dir).args(args).output().unwrap();
    let took = start.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("silo-dem {args:?}: {} in {took:?}\n{stderr}", out.status);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(took < AT_ONCE, "{args:?} took {took:?}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        !stderr.contains("filled"),
        "{args:?} filled first:\n{stderr}"
    );
    for part in expect {
        assert!(stderr.contains(part), "{args:?}: '{stderr}' lacks '{part}'");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn simulate_refuses_an_unusable_out_at_once() {
    let dir = scratch("paths_simulate_out");
    let file = a_file(&dir);
    let ro = read_only_dir(&dir);
    refused(
        &dir,
        &["simulate", "--out", s(&file)],
        &[s(&file), "is a file, not a directory"],
    );
    let under = file.join("out");
    refused(
        &dir,
        &["simulate", "--out", s(&under)],
        &[s(&under), "lies under", "plain.txt, which is a file"],
    );
    let inside = ro.join("out");
    refused(
        &dir,
        &["simulate", "--out", s(&inside)],
        &[s(&inside), "Permission denied"],
    );
    refused(
        &dir,
        &["simulate", "--out", s(&ro)],
        &["cannot write in", s(&ro), "Permission denied"],
    );
}

#[cfg(feature = "record")]
#[test]
fn an_unusable_out_leaves_no_recording_behind() {
    let dir = scratch("paths_simulate_out_first");
    let file = a_file(&dir);
    let mcap = dir.join("run.mcap");
    refused(
        &dir,
        &["simulate", "--out", s(&file), "--record", s(&mcap)],
        &[s(&file), "is a file, not a directory"],
    );
    assert!(
        !mcap.exists(),
        "{} was written before --out was refused",
        mcap.display()
    );
}

#[cfg(feature = "record")]
#[test]
fn simulate_refuses_unusable_recordings_at_once() {
    let dir = scratch("paths_simulate_record");
    let file = a_file(&dir);
    let ro = read_only_dir(&dir);
    // A usable --out (it is checked first), writable by the unprivileged user too.
    let out = dir.join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o777)).unwrap();
    let under = file.join("run.mcap");
    refused(
        &dir,
        &["simulate", "--out", s(&out), "--record", s(&under)],
        &[s(&under), "lies under"],
    );
    let in_ro = ro.join("run.mcap");
    refused(
        &dir,
        &["simulate", "--out", s(&out), "--record", s(&in_ro)],
        &["cannot write in", s(&ro), "Permission denied"],
    );
    refused(
        &dir,
        &["simulate", "--out", s(&out), "--record", s(&dir)],
        &[s(&dir), "is a directory"],
    );
    refused(
        &dir,
        &["simulate", "--out", s(&out), "--record-bag", s(&file)],
        &[s(&file), "is a file, not a directory"],
    );
    let bag = ro.join("bag");
    refused(
        &dir,
        &["simulate", "--out", s(&out), "--record-bag", s(&bag)],
        &[s(&bag), "Permission denied"],
    );
}

#[test]
fn study_refuses_an_unusable_out_at_once() {
    let dir = scratch("paths_study");
    let file = a_file(&dir);
    let ro = read_only_dir(&dir);
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_config/paper_cases");
    for (out, reason) in [
        (file.clone(), "is a file, not a directory"),
        (file.join("study"), "lies under"),
        (ro.join("study"), "Permission denied"),
    ] {
        refused(
            &dir,
            &[
                "study",
                "paper",
                "--quick",
                "--cases-dir",
                s(&cases),
                "--out",
                s(&out),
            ],
            &[s(&out), reason],
        );
    }
}

#[cfg(all(feature = "ros", feature = "record"))]
#[test]
fn the_node_refuses_unusable_recordings_at_once() {
    let dir = scratch("paths_node");
    let file = a_file(&dir);
    let ro = read_only_dir(&dir);
    let under = file.join("node.mcap");
    refused(
        &dir,
        &["node", "--record", s(&under)],
        &[s(&under), "lies under"],
    );
    let bag = ro.join("bag");
    refused(
        &dir,
        &["node", "--record-bag", s(&bag)],
        &[s(&bag), "Permission denied"],
    );
}
