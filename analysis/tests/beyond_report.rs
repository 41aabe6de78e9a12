//! The beyond report (`results/beyond/report.md`) is rendered byte for byte from its committed
//! `beyond.json`: what `intentions reproduce --schemes population` writes once every run is played.

use std::path::PathBuf;

use analysis::report::beyond::{Beyond, BeyondMeta, render};
use serde_json::Value;

/// Marks a float literal turned into a string by [`exact`].
const FLOAT: char = '§';

/// `beyond.json` read with every float correctly rounded (`f64::from_str`), as it was written:
/// serde_json's default float parser may land one ulp off (it is fast, not exact), and the
/// runs' table prints some values that sit on a rounding edge (0.4115 at three decimals).
fn exact(json: &str) -> Beyond {
    // float literals (outside strings) become marked strings, then numbers again from std's parser
    let mut marked = String::with_capacity(json.len() * 2);
    let mut chars = json.chars().peekable();
    let mut in_string = false;
    while let Some(c) = chars.next() {
        if in_string {
            in_string = c != '"' || marked.ends_with('\\');
            marked.push(c);
        } else if c == '"' {
            in_string = true;
            marked.push(c);
        } else if c == '-' || c.is_ascii_digit() {
            let mut token = String::from(c);
            while let Some(&d) = chars.peek().filter(|d| "0123456789.eE+-".contains(**d)) {
                token.push(d);
                chars.next();
            }
            if token.contains(['.', 'e', 'E']) {
                marked.push_str(&format!("\"{FLOAT}{token}\""));
            } else {
                marked.push_str(&token);
            }
        } else {
            marked.push(c);
        }
    }
    let mut value: Value = serde_json::from_str(&marked).unwrap();
    unmark(&mut value);
    serde_json::from_value(value).unwrap()
}

fn unmark(v: &mut Value) {
    match v {
        Value::String(s) if s.starts_with(FLOAT) => {
            let x: f64 = s[FLOAT.len_utf8()..].parse().unwrap();
            *v = Value::from(x);
        }
        Value::Array(items) => items.iter_mut().for_each(unmark),
        Value::Object(map) => map.values_mut().for_each(unmark),
        _ => {}
    }
}

#[test]
fn the_delivered_beyond_report_is_rendered_byte_for_byte_from_its_beyond_json() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = repo.join("results/beyond");
    let beyond = exact(&std::fs::read_to_string(dir.join("beyond.json")).unwrap());
    let meta = BeyondMeta {
        command: "intentions reproduce --out results/beyond --schemes population --seeds 5 \
                  --population-seeds 6,7,8,9,10 --held-out results/paper --jobs 2 --cores 0,1"
            .into(),
        population_seeds: vec![1, 2, 3, 4, 5],
        held_out: PathBuf::from("results/paper"),
    };
    let rendered = render(&beyond, &meta);
    let delivered = std::fs::read_to_string(dir.join("report.md")).unwrap();
    if rendered != delivered {
        let out = std::env::temp_dir().join(format!(
            "intentions-beyond-report-{}.md",
            std::process::id()
        ));
        std::fs::write(&out, &rendered).unwrap();
        panic!(
            "results/beyond/report.md differs from the report rendered from beyond.json ({})",
            out.display()
        );
    }
}

#[test]
fn the_delivered_beyond_json_reads_back_exactly_and_writes_out_byte_for_byte() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let json = std::fs::read_to_string(repo.join("results/beyond/beyond.json")).unwrap();
    let beyond = exact(&json);
    assert_eq!(serde_json::to_string_pretty(&beyond).unwrap(), json);
}
