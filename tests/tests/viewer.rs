//! End-to-end: `intentions view` on a tiny trained run, opened in a real headless Chromium.
//!
//! The page's self-test (`view.html#selftest`) steps the player with its own keyboard handler and
//! writes what it drew into `<pre id="selftest">`; `chromium --dump-dom` hands the page back, and this
//! test compares the drawn agent positions with the positions recorded in the page's data. Chromium
//! comes from Debian's packages: `tests/setup-browser.sh` installs it when /usr/bin/chromium is missing.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use tests::{TempDir, assert_clean_failure, intentions, stderr, train_tiny};

const CHROMIUM: &str = "/usr/bin/chromium";

/// /usr/bin/chromium, installed by the repository's script if it is missing.
fn chromium() -> PathBuf {
    if !Path::new(CHROMIUM).exists() {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("setup-browser.sh");
        let out = Command::new("bash")
            .arg(&script)
            .output()
            .expect("bash runs");
        assert!(
            out.status.success() && Path::new(CHROMIUM).exists(),
            "the browser test needs Debian's chromium and {} could not install it:\n{}",
            script.display(),
            stderr(&out)
        );
    }
    PathBuf::from(CHROMIUM)
}

/// The DOM of `url` after its scripts ran, and Chromium's standard error.
fn dump_dom(url: &str, profile: &Path) -> (String, String) {
    let out = Command::new("timeout")
        .arg("120")
        .arg(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1280,800",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(url)
        .output()
        .expect("chromium runs");
    assert!(
        out.status.success(),
        "chromium failed ({}):\n{}",
        out.status,
        stderr(&out)
    );
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr(&out),
    )
}

/// The text between `open` and the next `close`.
fn between<'a>(text: &'a str, open: &str, close: &str) -> &'a str {
    let start = text
        .find(open)
        .unwrap_or_else(|| panic!("no {open:?} in the page"))
        + open.len();
    let len = text[start..].find(close).expect("a closing tag");
    &text[start..start + len]
}

fn unescape_html(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&")
}

fn point(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn tiny_run(run: &Path) {
    let out = train_tiny(
        run,
        &[
            "--episodes",
            "40",
            "--save-every",
            "20",
            "--metrics-every",
            "20",
            "--transport",
            "inproc",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn the_page_loads_without_errors_draws_the_arena_and_steps_to_the_recorded_positions() {
    let tmp = TempDir::new("viewer");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let page = tmp.path.join("view.html");
    let out = intentions(&[
        "view",
        run.to_str().unwrap(),
        "--episodes",
        "3",
        "--readout-episodes",
        "400",
        "--partners",
        "self,sheldon:1,nearest",
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("wrote"), "{}", stderr(&out));
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "the page loads nothing from the network"
    );
    let data: Value = serde_json::from_str(between(
        &html,
        "<script id=\"data\" type=\"application/json\">",
        "</script>",
    ))
    .expect("the embedded data is JSON");
    let seats = data["seats"].as_array().unwrap();
    let readers: Vec<bool> = seats.iter().map(|s| s["reader"] == true).collect();
    assert_eq!(
        readers,
        [true, false, false],
        "a Sheldon and a nearest partner are not read out"
    );
    assert_eq!(seats[1]["kind"], "sheldon");
    assert_eq!(seats[1]["spec"], "sheldon:1", "the zoo's 0-based text");
    assert_eq!(seats[1]["target"], 1);
    assert_eq!(seats[2]["kind"], "nearest");
    assert_eq!(seats[2]["spec"], "nearest");
    assert_eq!(data["features"], serde_json::json!(["obs", "h1", "h2"]));
    let episodes = data["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 3);
    let mut fitted = 0;
    for ep in episodes {
        assert_eq!(
            ep["positions"].as_array().unwrap().len(),
            26,
            "T + 1 states"
        );
        for f in 0..3 {
            assert!(ep["probs"][f][1].is_null(), "the Sheldon is no reader");
            assert!(
                ep["probs"][f][2].is_null(),
                "the nearest partner is no reader"
            );
            for reader in [0] {
                for target in 0..3 {
                    for t in 0..25 {
                        // null where the target ended on one landmark in too few probe episodes
                        if let Some(p) = ep["probs"][f][reader][target][t].as_array() {
                            let sum: f64 = p.iter().map(|v| v.as_f64().unwrap()).sum();
                            assert!((sum - 1.0).abs() < 1e-3, "probabilities sum to 1: {sum}");
                            fitted += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(
        fitted >= 3 * 3 * 25,
        "at least one fitted target per reader and feature"
    );

    let url = format!("file://{}#selftest", page.display());
    let (dom, log) = dump_dom(&url, &tmp.path.join("profile"));
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(
        console.is_empty(),
        "the page wrote to the console:\n{}",
        console.join("\n")
    );
    let report: Value = serde_json::from_str(&unescape_html(between(
        &dom,
        "<pre id=\"selftest\">",
        "</pre>",
    )))
    .expect("the self-test wrote JSON");
    assert_eq!(report["errors"], serde_json::json!([]), "JavaScript errors");
    for spec in ["self", "sheldon:1", "nearest"] {
        assert!(
            dom.contains(&format!("<code class=\"spec\">{spec}</code>")),
            "the seats list shows the spec {spec}"
        );
    }
    assert_eq!(report["played"], true, "space started playback");
    let shots = report["snapshots"].as_array().unwrap();
    let visited: Vec<(u64, u64)> = shots
        .iter()
        .map(|s| (s["episode"].as_u64().unwrap(), s["frame"].as_u64().unwrap()))
        .collect();
    assert_eq!(
        visited,
        [
            (0, 0),
            (0, 3),
            (0, 2),
            (0, 25),
            (0, 0),
            (1, 1),
            (1, 1),
            (1, 1),
            (1, 1)
        ],
        "→ ×3, ←, End, space twice, ↓ and →, f, then f round the rest of the features"
    );
    let features: Vec<&str> = shots[5..]
        .iter()
        .map(|s| s["feature"].as_str().unwrap())
        .collect();
    assert_eq!(
        features,
        ["h1", "h2", "obs", "h1"],
        "f moves to the next feature"
    );
    for shot in shots {
        let (e, s) = (
            shot["episode"].as_u64().unwrap() as usize,
            shot["frame"].as_u64().unwrap() as usize,
        );
        let recorded = episodes[e]["positions"][s].as_array().unwrap();
        let drawn = shot["positions"].as_array().unwrap();
        assert_eq!(drawn.len(), 3);
        for (d, r) in drawn.iter().zip(recorded) {
            let (d, r) = (point(d), point(r));
            assert!(
                (d[0] - r[0]).abs() < 1e-6 && (d[1] - r[1]).abs() < 1e-6,
                "{}: drawn {d:?}, recorded {r:?}",
                shot["label"]
            );
        }
        let (nonblank, pixels) = (
            shot["nonblank"].as_f64().unwrap(),
            shot["pixels"].as_f64().unwrap(),
        );
        assert!(
            nonblank > 0.02 * pixels,
            "the arena is drawn: {nonblank} of {pixels} pixels"
        );
        assert_eq!(shot["panel_rows"], 4, "one reader × (header + 3 targets)");
    }
    let moved = (0..3).any(|i| {
        let (a, b) = (
            point(&shots[0]["positions"][i]),
            point(&shots[1]["positions"][i]),
        );
        (a[0] - b[0]).abs() + (a[1] - b[1]).abs() > 1e-3
    });
    assert!(moved, "stepping moves the agents shown");
}

/// The data object embedded in a page.
fn page_data(html: &str) -> Value {
    serde_json::from_str(between(
        html,
        "<script id=\"data\" type=\"application/json\">",
        "</script>",
    ))
    .expect("the embedded data is JSON")
}

/// The page's self-test report, after checking that it wrote nothing to the console.
fn selftest(page: &Path, profile: &Path) -> Value {
    let url = format!("file://{}#selftest", page.display());
    let (dom, log) = dump_dom(&url, profile);
    let console: Vec<&str> = log.lines().filter(|l| l.contains(":CONSOLE")).collect();
    assert!(
        console.is_empty(),
        "the page wrote to the console:\n{}",
        console.join("\n")
    );
    serde_json::from_str(&unescape_html(between(
        &dom,
        "<pre id=\"selftest\">",
        "</pre>",
    )))
    .expect("the self-test wrote JSON")
}

fn states(play: &Value) -> Vec<Vec<[f64; 2]>> {
    play["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_array().unwrap().iter().map(point).collect())
        .collect()
}

fn close(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6)
}

#[test]
fn an_intervened_page_draws_both_plays_equal_until_the_onset_and_apart_where_they_part() {
    let tmp = TempDir::new("viewer-intervene");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let page = tmp.path.join("view.html");
    // (the tiny run's agents rarely end on one landmark: 3000 probe episodes give the readout of
    // agent 2's landmark enough of them to fit, with class means)
    let onset = 2;
    let out = intentions(&[
        "view",
        run.to_str().unwrap(),
        "--episodes",
        "3",
        "--readout-episodes",
        "3000",
        "--partners",
        "self,self,sheldon:0",
        "--intervene",
        &format!("1:2:{onset}:20"),
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("--intervene"), "{}", stderr(&out));
    let data = page_data(&std::fs::read_to_string(&page).unwrap());
    assert_eq!(
        data["intervention"],
        serde_json::json!({"reader": 0, "target": 1, "onset": onset, "scale": 20.0, "control": false})
    );
    let episodes = data["episodes"].as_array().unwrap();
    let mut parted = 0;
    let mut edited_steps = 0;
    for ep in episodes {
        let (a, b) = (states(ep), states(&ep["intervened"]));
        assert_eq!(b.len(), 26, "T + 1 states");
        for s in 0..=onset {
            assert_eq!(
                a[s], b[s],
                "the same reset and steps until the onset (state {s})"
            );
        }
        parted += usize::from(a[onset + 1..] != b[onset + 1..]);
        let norm = ep["edit"]["norm"].as_array().unwrap();
        assert_eq!(norm.len(), 25);
        assert!(
            norm[..onset].iter().all(Value::is_null),
            "off before the onset"
        );
        edited_steps += norm.iter().filter(|n| !n.is_null()).count();
        // the edit's L is where the reader ended in the original
        assert_eq!(ep["edit"]["landmark"], ep["nearest"][0]);
        assert!(
            ep["intervened"]["probs"][1][0][1][onset].is_array()
                || ep["probs"][1][0][1][onset].is_null()
        );
    }
    assert!(edited_steps > 0, "the edit was on somewhere");
    assert!(
        parted > 0,
        "a 20× edit changes some episode after the onset"
    );

    let report = selftest(&page, &tmp.path.join("profile"));
    assert_eq!(report["errors"], serde_json::json!([]), "JavaScript errors");
    let shots = report["snapshots"].as_array().unwrap();
    let mut compared_apart = 0;
    for shot in shots {
        let (e, s) = (
            shot["episode"].as_u64().unwrap() as usize,
            shot["frame"].as_u64().unwrap() as usize,
        );
        let ep = &episodes[e];
        let drawn = |v: &Value| -> Vec<[f64; 2]> {
            v["positions"]
                .as_array()
                .unwrap()
                .iter()
                .map(point)
                .collect()
        };
        let (left, right) = (drawn(shot), drawn(&shot["intervened"]));
        let (a, b) = (&states(ep)[s], &states(&ep["intervened"])[s]);
        let label = &shot["label"];
        assert!(
            close(&left, a),
            "{label}: left arena drew {left:?}, recorded {a:?}"
        );
        assert!(
            close(&right, b),
            "{label}: right arena drew {right:?}, recorded {b:?}"
        );
        if s <= onset {
            assert!(
                close(&left, &right),
                "{label}: the arenas agree until the onset"
            );
        } else if !close(a, b) {
            assert!(
                !close(&left, &right),
                "{label}: the arenas differ where the plays do"
            );
            compared_apart += 1;
        }
        for arena in [shot, &shot["intervened"]] {
            let (nonblank, pixels) = (
                arena["nonblank"].as_f64().unwrap(),
                shot["pixels"].as_f64().unwrap(),
            );
            assert!(
                nonblank > 0.02 * pixels,
                "{label}: an arena is drawn: {nonblank} of {pixels}"
            );
        }
        let on = ep["edit"]["norm"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|n| !n.is_null())
            .count();
        assert_eq!(
            shot["intervened"]["strip_on"], on,
            "{label}: the strip marks the edited steps"
        );
        let now = shot["intervened"]["strip_now"].as_i64().unwrap();
        assert_eq!(
            now,
            if s < 25 { s as i64 } else { -1 },
            "{label}: the strip's current step"
        );
        assert!(
            shot["intervened"]["caption"]
                .as_str()
                .unwrap()
                .contains("agent 1's h1 told"),
            "{label}: {}",
            shot["intervened"]["caption"]
        );
        assert_eq!(
            shot["panel_rows"],
            2 * (1 + 2 * 3),
            "two readers × (header + 3 targets × original and intervened)"
        );
    }
    assert!(
        compared_apart > 0,
        "some snapshot after the onset shows the plays apart"
    );
}

#[test]
fn bad_view_requests_fail_with_the_flag_or_file_named() {
    let tmp = TempDir::new("viewer-bad");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let r = run.to_str().unwrap();
    let out_file = tmp.path.join("v.html");
    let o = out_file.to_str().unwrap();
    let missing = tmp.path.join("nope");
    assert_clean_failure(
        &intentions(&["view", missing.to_str().unwrap(), "--out", o]),
        "no such checkpoint file or run directory",
    );
    let empty = tmp.path.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_clean_failure(
        &intentions(&["view", empty.to_str().unwrap(), "--out", o]),
        "no checkpoint",
    );
    // the zoo's parser and resolver name the bad part
    for (partners, message) in [
        ("self,sheldon:x,self", "landmark `x` is not an index"),
        ("self,,self", "partner 1 of `self,,self` is empty"),
        ("self,nearest:2,self", "`nearest` takes no argument"),
        ("self,sheldon:0", "2 partners for 3 slots"),
        ("self,self,sheldon:3", "landmark 3 is out of range"),
        ("self,self:3,nearest", "agent 3 is out of range"),
        ("sheldon:0,nearest,random", "no reader"),
    ] {
        let out = intentions(&["view", r, "--partners", partners, "--out", o]);
        assert_clean_failure(&out, "--partners");
        assert!(
            stderr(&out).contains(message),
            "{partners}: {}",
            stderr(&out)
        );
    }
    assert_clean_failure(
        &intentions(&["view", r, "--episodes", "0", "--out", o]),
        "--episodes",
    );
    let nowhere = tmp.path.join("no-such-folder/v.html");
    assert_clean_failure(
        &intentions(&["view", r, "--out", nowhere.to_str().unwrap()]),
        "does not exist",
    );
    assert_clean_failure(
        &intentions(&["view", r, "--out", tmp.path.to_str().unwrap()]),
        "is a directory",
    );
    for (flags, needle) in [
        (vec!["--intervene", "1:2"], "expected READER:TARGET:ONSET"),
        (vec!["--intervene", "1:2:x"], "expected READER:TARGET:ONSET"),
        (vec!["--intervene", "0:2:3"], "agents count from 1"),
        (
            vec!["--intervene", "1:4:0"],
            "agent 4: this run has 3 agents",
        ),
        (
            vec!["--intervene", "2:2:0"],
            "reader and target are both agent 2",
        ),
        (
            vec!["--partners", "self,sheldon:0,self", "--intervene", "2:1:0"],
            "agent 2 is `sheldon:0`",
        ),
        (
            vec!["--partners", "self,self:0,nearest", "--intervene", "2:1:0"],
            "agent 2 is `self:0`",
        ),
        (
            vec!["--intervene", "1:2:25"],
            "onset 25: the episodes have 25 steps",
        ),
        (vec!["--intervene", "1:2:3:0"], "scale 0: must be positive"),
        (vec!["--intervene", "1:2:3:-2"], "must be positive"),
    ] {
        let mut args = vec!["view", r, "--out", o];
        args.extend(flags);
        let out = intentions(&args);
        assert_clean_failure(&out, "--intervene");
        assert_clean_failure(&out, needle);
    }
    assert_clean_failure(
        &intentions(&["view", r, "--intervene-control", "--out", o]),
        "--intervene",
    );
    assert!(!out_file.exists(), "no page from a refused request");
}

#[test]
fn a_run_with_probes_is_read_out_from_its_own_probes_npz() {
    let tmp = TempDir::new("viewer-probes");
    let run = tmp.path.join("run");
    tiny_run(&run);
    let r = run.to_str().unwrap();
    let out = intentions(&["evaluate", r, "--episodes", "150", "--probe"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let page = tmp.path.join("view.html");
    let out = intentions(&[
        "view",
        r,
        "--episodes",
        "2",
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("150 self-play episodes") && stderr(&out).contains("probes.npz"),
        "{}",
        stderr(&out)
    );
    let html = std::fs::read_to_string(&page).unwrap();
    let data: Value = serde_json::from_str(between(
        &html,
        "<script id=\"data\" type=\"application/json\">",
        "</script>",
    ))
    .unwrap();
    assert_eq!(data["meta"]["readout_episodes"], 150);
    assert!(
        data["meta"]["readout_source"]
            .as_str()
            .unwrap()
            .ends_with("probes.npz")
    );
}

/// A run with the intention objective: its heads' predictions are one more feature of the page, a
/// distribution over the landmarks for every other agent (none for the reader itself), and the page
/// draws that panel without a JavaScript error.
#[test]
fn an_intention_runs_page_shows_its_heads_predictions_as_one_more_feature() {
    let tmp = TempDir::new("viewer-intention");
    let run = tmp.path.join("run");
    let out = train_tiny(
        &run,
        &[
            "--episodes",
            "40",
            "--save-every",
            "40",
            "--transport",
            "inproc",
            "--intention-weight",
            "1",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let page = tmp.path.join("view.html");
    let out = intentions(&[
        "view",
        run.to_str().unwrap(),
        "--episodes",
        "2",
        "--readout-episodes",
        "200",
        "--partners",
        "self,self,sheldon:0",
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let data = page_data(&std::fs::read_to_string(&page).unwrap());
    assert_eq!(
        data["features"],
        serde_json::json!(["obs", "h1", "h2", "head"])
    );
    let head = 3;
    for ep in data["episodes"].as_array().unwrap() {
        let probs = &ep["probs"][head];
        assert!(probs[2].is_null(), "a Sheldon has no head");
        for reader in 0..2 {
            for target in 0..3 {
                for step in probs[reader][target].as_array().unwrap() {
                    if target == reader {
                        assert!(step.is_null(), "no prediction of itself");
                        continue;
                    }
                    let p: Vec<f64> = serde_json::from_value(step.clone()).unwrap();
                    assert_eq!(p.len(), 3);
                    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-3, "{p:?}");
                }
            }
        }
    }
    assert!(data["accuracy"][head][0][1][0].is_number());
    let report = selftest(&page, &tmp.path.join("profile"));
    assert_eq!(report["errors"], serde_json::json!([]), "JavaScript errors");
    let shots = report["snapshots"].as_array().unwrap();
    let shown = shots
        .iter()
        .find(|s| s["feature"] == "head")
        .expect("the head's panel was shown");
    assert!(shown["panel_rows"].as_u64().unwrap() > 0, "{shown}");
}
