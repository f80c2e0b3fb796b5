//! The first example (examples/bouncing_sphere.rs) builds and runs, and the rebound it prints
//! is the analytic one: e² of the drop height.

mod common;

/// Builds and runs an example with the cargo, profile and target directory of this test, so
/// that the binary run is never a stale one lying in target/.
fn run_example(name: &str) -> String {
    let mut cmd = common::examples::cargo_like_this_test(&["run", "--quiet", "--example", name]);
    let out = cmd.output().expect("run cargo run --example");
    assert!(
        out.status.success(),
        "example {name} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// The number printed right after `label`.
fn number_after(text: &str, label: &str) -> f64 {
    let rest = &text[text
        .find(label)
        .unwrap_or_else(|| panic!("no '{label}' in {text}"))..];
    rest[label.len()..]
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number after '{label}' in {text}"))
}

#[test]
fn the_bouncing_sphere_rebounds_to_e_squared_of_its_drop() {
    let out = run_example("bouncing_sphere");
    let rebound = number_after(&out, "rebound height");
    let analytic = number_after(&out, "analytic e²·h =");
    // e = 0.8 from 0.1 m: 0.064 m. Gravity acting during the 0.2 ms contact makes the
    // measured rebound differ from e²h by a few tenths of a per cent.
    assert!((analytic - 0.064).abs() < 1e-9, "{out}");
    assert!(
        (rebound / analytic - 1.0).abs() < 0.01,
        "rebound {rebound} m against {analytic} m: {out}"
    );
}
