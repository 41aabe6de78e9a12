//! Every fixture trajectory of the original MPE code (tests/fixtures/mpe_paper) is reproduced to 1e-9.

use std::path::PathBuf;

use mpe::scenario::Scenario;
use serde_json::Value;

fn fixture_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/mpe_paper");
    assert!(dir.is_dir(), "fixtures not found at {}", dir.display());
    dir
}

/// Walks two JSON values side by side; numbers must agree to `tol`, everything else exactly.
fn compare(expected: &Value, actual: &Value, path: &str, tol: f64, worst: &mut f64) {
    match (expected, actual) {
        (Value::Number(e), Value::Number(a)) => {
            let (e, a) = (e.as_f64().unwrap(), a.as_f64().unwrap());
            let diff = (e - a).abs();
            *worst = worst.max(diff);
            assert!(
                diff <= tol,
                "{path}: expected {e}, got {a} (|diff| = {diff:e})"
            );
        }
        (Value::Array(e), Value::Array(a)) => {
            assert_eq!(e.len(), a.len(), "{path}: lengths differ");
            for (i, (e, a)) in e.iter().zip(a).enumerate() {
                compare(e, a, &format!("{path}[{i}]"), tol, worst);
            }
        }
        (Value::Object(e), Value::Object(a)) => {
            let ek: Vec<_> = e.keys().collect();
            let ak: Vec<_> = a.keys().collect();
            assert_eq!(ek, ak, "{path}: keys differ");
            for (k, e) in e {
                compare(e, &a[k], &format!("{path}.{k}"), tol, worst);
            }
        }
        _ => assert_eq!(expected, actual, "{path}"),
    }
}

#[test]
fn every_fixture_trajectory_is_reproduced_to_1e9() {
    let dir = fixture_dir();
    let mut count = 0;
    let mut worst = 0.0f64;
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with("scenario_") && n.ends_with(".json"))
        .collect();
    names.sort();
    for name in names {
        let scenario =
            Scenario::from_json(&std::fs::read_to_string(dir.join(&name)).unwrap()).unwrap();
        let expected_name = name.replace("scenario_", "expected_");
        let expected: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(&expected_name)).unwrap())
                .unwrap();
        let actual = serde_json::to_value(scenario.replay()).unwrap();
        compare(&expected, &actual, &expected_name, 1e-9, &mut worst);
        count += 1;
    }
    assert!(count >= 16, "expected at least 16 fixtures, found {count}");
    eprintln!("{count} fixtures, worst |diff| = {worst:e}");
}
