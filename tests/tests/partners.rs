//! End-to-end: `intentions evaluate --partners` and `intentions crossplay` on tiny trained runs.

use std::path::Path;

use serde_json::Value;
use tests::{TempDir, intentions, stderr, stdout, train_tiny};

fn assert_clean_failure(out: &std::process::Output, needles: &[&str]) {
    assert!(!out.status.success(), "expected failure:\n{}", stdout(out));
    let err = stderr(out);
    for needle in needles {
        assert!(
            err.contains(needle),
            "stderr does not mention {needle:?}:\n{err}"
        );
    }
    assert!(
        !err.contains("panicked"),
        "a user mistake must not panic:\n{err}"
    );
}

/// A tiny inproc run of `scheme`: 40 episodes, 16 hidden units.
fn tiny_run(dir: &Path, scheme: &str) {
    let out = train_tiny(
        dir,
        &[
            "--transport",
            "inproc",
            "--scheme",
            scheme,
            "--episodes",
            "40",
            "--save-every",
            "40",
            "--metrics-every",
            "20",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
}

fn json(out: &std::process::Output) -> Value {
    assert!(out.status.success(), "{}", stderr(out));
    serde_json::from_str(&stdout(out)).expect("one JSON object")
}

#[test]
fn the_own_agents_as_partners_give_the_evaluation_exactly() {
    let tmp = TempDir::new("partners-own");
    for scheme in ["vanilla", "ensemble"] {
        let run = tmp.path.join(scheme);
        tiny_run(&run, scheme);
        let path = run.to_str().unwrap();
        let plain = json(&intentions(&[
            "evaluate",
            path,
            "--episodes",
            "50",
            "--json",
        ]));
        let own = format!("self,{path}:1,self:2");
        let mut lineup = json(&intentions(&[
            "evaluate",
            path,
            "--episodes",
            "50",
            "--json",
            "--partners",
            &own,
        ]));
        let partners = lineup
            .as_object_mut()
            .unwrap()
            .remove("partners")
            .expect("a partners key");
        assert_eq!(partners[0], "self");
        assert_eq!(partners[2], "self:2");
        // the JSON text of every metric, so every bit of every float
        assert_eq!(lineup.to_string(), plain.to_string(), "{scheme}");
    }
}

#[test]
fn scripted_noisy_and_foreign_partners_are_evaluated_with_the_usual_keys() {
    let tmp = TempDir::new("partners-zoo");
    let (a, b) = (tmp.path.join("a"), tmp.path.join("b"));
    tiny_run(&a, "vanilla");
    tiny_run(&b, "shared");
    let spec = format!("sheldon:0,noisy:{}:1:0.5,random", b.display());
    let args = [
        "evaluate",
        a.to_str().unwrap(),
        "--episodes",
        "30",
        "--json",
        "--partners",
        &spec,
    ];
    let report = json(&intentions(&args));
    assert_eq!(report["episodes"], 30);
    assert_eq!(report["exactly_one"].as_array().unwrap().len(), 3);
    assert_eq!(
        report["partners"][1],
        format!("noisy:{}:1:0.5", b.display())
    );
    assert_eq!(json(&intentions(&args)), report, "seeded: the same again");
    let text = intentions(&[
        "evaluate",
        a.to_str().unwrap(),
        "--episodes",
        "10",
        "--partners",
        "nearest,nearest,self",
    ]);
    assert!(text.status.success(), "{}", stderr(&text));
    assert!(stdout(&text).contains("partners                nearest, nearest, self"));
}

#[test]
fn bad_partners_are_refused_naming_the_part_that_is_wrong() {
    let tmp = TempDir::new("partners-bad");
    let run = tmp.path.join("run");
    tiny_run(&run, "vanilla");
    let path = run.to_str().unwrap();
    let empty = tmp.path.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let evaluate =
        |spec: &str| intentions(&["evaluate", path, "--episodes", "5", "--partners", spec]);
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            "sheldon:x,self,self".into(),
            vec!["--partners", "landmark `x`"],
        ),
        (
            format!("noisy:{path}:0:0,self,self"),
            vec!["tau `0`", "positive"],
        ),
        (format!("self,{path}:one,self"), vec!["agent `one`"]),
        (
            "self,,self".into(),
            vec!["partner 1 of `self,,self` is empty"],
        ),
        ("self,self".into(), vec!["2 partners for 3 slots"]),
        (
            "self:7,self,self".into(),
            vec!["`self:7`", "agent 7 is out of range"],
        ),
        (
            "sheldon:5,self,self".into(),
            vec!["landmark 5 is out of range"],
        ),
        (
            "self:0.1,self,self".into(),
            vec!["member", "this run is vanilla"],
        ),
        (
            "self,/no/such/run,self".into(),
            vec!["/no/such/run", "no such run directory"],
        ),
        (
            format!("self,{},self", empty.display()),
            vec!["no checkpoint in"],
        ),
        (
            "self,randm,self".into(),
            vec!["`randm`", "sheldon:L, nearest, random"],
        ),
    ];
    for (spec, needles) in cases {
        assert_clean_failure(&evaluate(&spec), &needles);
    }
    assert_clean_failure(
        &intentions(&[
            "evaluate",
            path,
            "--sheldon",
            "--partners",
            "self,self,self",
        ]),
        &["--sheldon", "--partners"],
    );
}

#[test]
fn the_crossplay_matrix_is_written_once_and_does_not_depend_on_the_threads() {
    let tmp = TempDir::new("crossplay");
    let (a, b) = (tmp.path.join("vanilla-1"), tmp.path.join("shared-1"));
    tiny_run(&a, "vanilla");
    tiny_run(&b, "shared");
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let out1 = tmp.path.join("m1");
    let out2 = tmp.path.join("m2");
    let run = |out: &Path, threads: &str, extra: &[&str]| {
        let mut args = vec![
            "crossplay",
            a,
            b,
            "--episodes",
            "40",
            "--lanes",
            "16",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        args.extend_from_slice(extra);
        intentions(&args)
    };
    let first = run(&out1, "1", &["--json"]);
    let summary = json(&first);
    assert_eq!(summary["runs"][0]["label"], "vanilla-1");
    assert_eq!(summary["runs"][1]["scheme"], "shared");
    assert_eq!(summary["all_covered"].as_array().unwrap().len(), 2);
    assert!(summary["schemes"][0]["self_play"]["mean"].is_number());
    let second = run(&out2, "2", &[]);
    assert!(second.status.success(), "{}", stderr(&second));
    assert!(stdout(&second).contains("cross-play: 2 runs, 12 cells of 40 episodes (seed 1)"));
    let csv1 = std::fs::read_to_string(out1.join("crossplay.csv")).unwrap();
    assert_eq!(
        csv1,
        std::fs::read_to_string(out2.join("crossplay.csv")).unwrap()
    );
    assert_eq!(csv1.lines().count(), 13);
    assert!(csv1.contains("\nvanilla-1,vanilla,shared-1,shared,0,40,"));
    assert!(out1.join("crossplay.json").is_file());
    assert!(out1.join("figures/crossplay.png").is_file());

    // the diagonal: the run's own evaluation with the matrix's seed, up to the batched rounding
    let own = json(&intentions(&[
        "evaluate",
        a,
        "--episodes",
        "40",
        "--seed",
        "1",
        "--json",
    ]));
    let cells: Value =
        serde_json::from_str(&std::fs::read_to_string(out1.join("crossplay.json")).unwrap())
            .unwrap();
    let diagonal = &cells["cells"][0];
    assert_eq!(
        (diagonal["row"].clone(), diagonal["col"].clone()),
        (0.into(), 0.into())
    );
    let close = |key: &str, tol: f64| {
        let (x, y) = (diagonal[key].as_f64().unwrap(), own[key].as_f64().unwrap());
        assert!((x - y).abs() <= tol, "{key}: {x} vs {y}");
    };
    close("all_covered", 0.05);
    close("mean_min_dist", 1e-3);

    assert_clean_failure(&run(&out1, "1", &[]), &["already holds", "--force"]);
    let forced = run(&out1, "2", &["--force"]);
    assert!(forced.status.success(), "{}", stderr(&forced));
}

#[test]
fn bad_crossplay_runs_are_refused_by_name() {
    let tmp = TempDir::new("crossplay-bad");
    let run = tmp.path.join("run");
    tiny_run(&run, "vanilla");
    let path = run.to_str().unwrap();
    let out = tmp.path.join("out");
    let out = out.to_str().unwrap();
    let empty = tmp.path.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_clean_failure(
        &intentions(&["crossplay", path, "/no/such/run", "--out", out]),
        &["/no/such/run", "no such checkpoint file or run directory"],
    );
    assert_clean_failure(
        &intentions(&["crossplay", path, empty.to_str().unwrap(), "--out", out]),
        &["no checkpoint in"],
    );
    let trailing = format!("{path}/");
    assert_clean_failure(
        &intentions(&["crossplay", path, &trailing, "--out", out]),
        &["the same checkpoint as"],
    );
    assert_clean_failure(
        &intentions(&["crossplay", path, "--episodes", "0", "--out", out]),
        &["--episodes must be positive"],
    );
    assert!(
        !Path::new(out).exists(),
        "nothing written for refused input"
    );
}
