//! End-to-end: the population scheme (Fictitious Co-Play, docs/partners.md). Tiny vanilla runs are its
//! frozen partners; a population run trains inproc and in lockstep to the same checkpoints, records
//! its population, leaves the partners untouched, evaluates and plays in the cross-play matrix, and
//! every bad flag is refused with a message that names it.

use std::path::Path;

use common::checkpoint::Checkpoint;
use common::config::Scheme;
use tests::{TempDir, assert_clean_failure, intentions, stderr, train_tiny};

/// A tiny vanilla run with checkpoints at 24 and 48 episodes (its population entries: the ones
/// nearest a third and two thirds, 24, and the final one, 48).
fn partner_run(dir: &Path, seed: &str) {
    partner_run_with(dir, seed, &[]);
}

/// A 48-episode vanilla partner run, with `extra` flags.
fn partner_run_with(dir: &Path, seed: &str, extra: &[&str]) {
    let mut flags = vec![
        "--transport",
        "inproc",
        "--episodes",
        "48",
        "--save-every",
        "24",
        "--seed",
        seed,
    ];
    flags.extend_from_slice(extra);
    let out = train_tiny(dir, &flags);
    assert!(out.status.success(), "{}", stderr(&out));
}

fn population_flags<'a>(population: &'a str, learners: &'a str) -> Vec<&'a str> {
    population_flags_for(population, learners, "48", "24")
}

/// The population scheme's flags for a run of `episodes` episodes, seed 5.
fn population_flags_for<'a>(
    population: &'a str,
    learners: &'a str,
    episodes: &'a str,
    save_every: &'a str,
) -> Vec<&'a str> {
    vec![
        "--scheme",
        "population",
        "--population",
        population,
        "--population-learners",
        learners,
        "--episodes",
        episodes,
        "--save-every",
        save_every,
        "--seed",
        "5",
    ]
}

#[test]
fn a_population_run_trains_the_same_inproc_and_in_lockstep_and_records_its_partners() {
    let tmp = TempDir::new("population");
    let (p1, p2) = (tmp.path.join("vanilla-1"), tmp.path.join("vanilla-2"));
    partner_run(&p1, "1");
    partner_run(&p2, "2");
    let population = format!("{},{}", p1.display(), p2.display());
    let partner_before = std::fs::read(p1.join("checkpoints/ckpt-000000048.bin")).unwrap();
    for learners in ["1", "2"] {
        let (a, b) = (
            tmp.path.join(format!("population-{learners}-inproc")),
            tmp.path.join(format!("population-{learners}-lockstep")),
        );
        let flags = population_flags(&population, learners);
        let out = train_tiny(&a, &[&["--transport", "inproc"][..], &flags].concat());
        assert!(out.status.success(), "inproc: {}", stderr(&out));
        let out = train_tiny(
            &b,
            &[
                &[
                    "--actors",
                    "1",
                    "--lockstep",
                    "--eval-episodes",
                    "10",
                    "--final-eval-episodes",
                    "20",
                ][..],
                &flags,
            ]
            .concat(),
        );
        assert!(out.status.success(), "lockstep: {}", stderr(&out));
        for ckpt in ["ckpt-000000024.bin", "ckpt-000000048.bin"] {
            let x = std::fs::read(a.join("checkpoints").join(ckpt)).unwrap();
            let y = std::fs::read(b.join("checkpoints").join(ckpt)).unwrap();
            assert!(
                x == y,
                "learners {learners}: {ckpt} differs between inproc and lockstep"
            );
        }
        let c = Checkpoint::load(&a.join("checkpoints/ckpt-000000048.bin")).unwrap();
        assert_eq!(c.config.train.scheme, Scheme::Population);
        assert_eq!(c.agents.len(), learners.parse::<usize>().unwrap());
        assert!(c.progress.update_rounds > 0, "no update ran");
        let population = c.config.population.as_ref().unwrap();
        // each run directory stands for its checkpoints at a third, two thirds (both 24) and the end
        let names: Vec<String> = population
            .members
            .iter()
            .map(|m| m.checkpoint.display().to_string())
            .collect();
        assert_eq!(names.len(), 4, "{names:?}");
        assert!(names[0].ends_with("vanilla-1/checkpoints/ckpt-000000024.bin"));
        assert!(names[3].ends_with("vanilla-2/checkpoints/ckpt-000000048.bin"));
        assert!(
            b.join("eval-final.json").is_file(),
            "the evaluator evaluated the final checkpoint"
        );
    }
    assert_eq!(
        std::fs::read(p1.join("checkpoints/ckpt-000000048.bin")).unwrap(),
        partner_before,
        "the partners are frozen"
    );

    // the learner plays with the partners of the zoo and in the cross-play matrix
    let run = tmp.path.join("population-1-inproc");
    let out = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--episodes",
        "20",
        "--sheldon",
        "--json",
    ]);
    assert!(out.status.success(), "evaluate: {}", stderr(&out));
    let lineup = format!("self,{}:1,nearest", p2.display());
    let out = intentions(&[
        "evaluate",
        run.to_str().unwrap(),
        "--episodes",
        "20",
        "--partners",
        &lineup,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "evaluate --partners: {}",
        stderr(&out)
    );
    let matrix = tmp.path.join("crossplay");
    let out = intentions(&[
        "crossplay",
        run.to_str().unwrap(),
        p1.to_str().unwrap(),
        p2.to_str().unwrap(),
        "--episodes",
        "20",
        "--out",
        matrix.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "crossplay: {}", stderr(&out));
    assert!(matrix.join("crossplay.csv").is_file());

    // a population run resumes from a checkpoint (its seatings name partner networks)
    let final_ckpt = run.join("checkpoints/ckpt-000000048.bin");
    std::fs::remove_file(&final_ckpt).unwrap();
    let out = intentions(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "resume: {}", stderr(&out));
    let c = Checkpoint::load(&final_ckpt).unwrap();
    assert_eq!(c.progress.episodes, 48);
}

#[test]
fn bad_population_flags_are_refused_naming_what_is_wrong() {
    let tmp = TempDir::new("population-bad");
    let partner = tmp.path.join("vanilla-1");
    partner_run(&partner, "1");
    let p = partner.to_str().unwrap();
    let run = tmp.path.join("run");
    let out = train_tiny(&run, &["--transport", "inproc", "--scheme", "population"]);
    assert_clean_failure(&out, "--population");
    let missing = tmp.path.join("nowhere");
    let out = train_tiny(
        &run,
        &[
            "--transport",
            "inproc",
            "--scheme",
            "population",
            "--population",
            missing.to_str().unwrap(),
        ],
    );
    assert_clean_failure(&out, "nowhere");
    let out = train_tiny(&run, &["--transport", "inproc", "--population", p]);
    assert_clean_failure(&out, "only for --scheme population");
    let out = train_tiny(
        &run,
        &[
            "--transport",
            "inproc",
            "--scheme",
            "population",
            "--population",
            p,
            "--population-learners",
            "3",
        ],
    );
    assert_clean_failure(&out, "population.learners");
    // partners of another width cannot act beside the learners
    let narrow = tmp.path.join("narrow");
    let out = intentions(&[
        "train",
        "--run-dir",
        narrow.to_str().unwrap(),
        "--transport",
        "inproc",
        "--episodes",
        "20",
        "--min-replay",
        "400",
        "--batch-size",
        "64",
        "--hidden",
        "8",
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = train_tiny(
        &run,
        &[
            "--transport",
            "inproc",
            "--force",
            "--scheme",
            "population",
            "--population",
            narrow.to_str().unwrap(),
        ],
    );
    assert_clean_failure(&out, "hidden units");
}

/// The flags of a tiny `reproduce`: small networks, 60 episodes, inproc, 60 evaluation episodes.
const TINY_GRID: &[&str] = &[
    "--episodes",
    "60",
    "--eval-episodes",
    "60",
    "--hidden",
    "16",
    "--batch-size",
    "64",
    "--min-replay",
    "400",
    "--transport",
    "inproc",
    "--jobs",
    "2",
];

#[test]
fn reproduce_trains_the_partners_then_the_population_and_reports_it_against_held_out_runs() {
    let tmp = TempDir::new("population-reproduce");
    let (paper, beyond) = (tmp.path.join("paper"), tmp.path.join("beyond"));
    let (paper_s, beyond_s) = (paper.to_str().unwrap(), beyond.to_str().unwrap());
    let grid = |args: &[&str]| intentions(&[&["reproduce"][..], args, TINY_GRID].concat());
    let out = grid(&[
        "--out",
        paper_s,
        "--schemes",
        "vanilla,shared",
        "--seeds",
        "2",
    ]);
    assert!(out.status.success(), "held-out grid: {}", stderr(&out));
    let population = [
        "--out",
        beyond_s,
        "--schemes",
        "population",
        "--seeds",
        "2",
        "--population-seeds",
        "3,4",
    ];
    // without held-out partners the runs train, and the report names the missing flag
    let out = grid(&population);
    assert_clean_failure(&out, "--held-out");
    for run in ["vanilla-3", "vanilla-4", "population-1", "population-2"] {
        assert!(
            beyond.join("runs").join(run).join("summary.json").is_file(),
            "{run} trained"
        );
    }
    let c =
        Checkpoint::load(&beyond.join("runs/population-1/checkpoints/ckpt-000000060.bin")).unwrap();
    let members = &c.config.population.as_ref().unwrap().members;
    // 60-episode partners have one checkpoint, their final one, which stands for all three
    assert_eq!(members.len(), 2);
    assert!(
        members[0]
            .checkpoint
            .ends_with("vanilla-3/checkpoints/ckpt-000000060.bin")
    );
    // the same command with --held-out reuses every run and writes the report
    let out = grid(&[&population[..], &["--held-out", paper_s]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    let report = std::fs::read_to_string(beyond.join("report.md")).unwrap();
    for needle in [
        "| population | 2 |",
        "| vanilla | 2 |",
        "| shared | 2 |",
        "held-out",
        "## What training against a population changes",
        "**The gap.** Vanilla agents cover all landmarks in",
        "| held-out vanilla partners (cross-play) | vanilla |",
        "**In short** (the differences are in the table).",
        "## The cross-play matrix",
    ] {
        assert!(
            report.contains(needle),
            "report.md lacks {needle:?}:\n{report}"
        );
    }
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(beyond.join("beyond.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 6);
    assert_eq!(json["matrix"].as_array().unwrap().len(), 3, "{json}");
    for file in [
        "crossplay/crossplay.csv",
        "figures/beyond.png",
        ".gitignore",
    ] {
        assert!(beyond.join(file).is_file(), "{file}");
    }
    let ignore = std::fs::read_to_string(beyond.join(".gitignore")).unwrap();
    assert!(ignore.contains("!runs/vanilla-*/checkpoints/"), "{ignore}");
}

/// The repository's committed results.
fn results() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../results")
}

/// Every `runs/` folder of a grid under `dir`, at any depth.
fn runs_folders(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if !path.is_dir() {
            continue;
        }
        if path.file_name().is_some_and(|n| n == "runs") {
            found.push(path);
        } else {
            found.extend(runs_folders(&path));
        }
    }
    found
}

#[test]
fn committed_run_directories_name_their_files_relative_to_themselves() {
    let mut checked = 0;
    for runs in runs_folders(&results()) {
        for run in std::fs::read_dir(&runs).unwrap() {
            let run = run.unwrap().path();
            if let Ok(file) = common::config::ConfigFile::load(&run.join("config.toml")) {
                for m in file.run.population.iter().flat_map(|p| &p.members) {
                    assert!(m.checkpoint.is_relative(), "{}: {m:?}", run.display());
                    checked += 1;
                }
            }
            let Ok(text) = std::fs::read_to_string(run.join("eval-final.json")) else {
                continue;
            };
            let json: serde_json::Value = serde_json::from_str(&text).unwrap();
            let paths = [
                &json["sheldon_figure"],
                &json["probes"],
                &json["readout"]["path"],
                &json["readout"]["figure"],
            ];
            for p in paths.into_iter().filter_map(serde_json::Value::as_str) {
                // inside the run directory and named from it, not from where a command ran
                let inside = Path::new(p).is_relative()
                    && !p.starts_with("..")
                    && !Path::new(p).starts_with("results");
                assert!(inside, "{}: {p}", run.display());
                checked += 1;
            }
        }
    }
    assert!(
        checked > 100,
        "only {checked} paths found under {}",
        results().display()
    );
}

#[test]
fn a_copy_of_a_committed_population_run_elsewhere_finds_its_partners() {
    let tmp = TempDir::new("population-moved");
    let runs = results().join("beyond/runs");
    let copy = tmp.path.join("elsewhere/runs");
    let run = copy.join("population-1");
    std::fs::create_dir_all(run.join("checkpoints")).unwrap();
    std::fs::copy(
        runs.join("population-1/config.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let final_ckpt = Checkpoint::file_name(100_000);
    std::fs::copy(
        runs.join("population-1/checkpoints").join(&final_ckpt),
        run.join("checkpoints").join(&final_ckpt),
    )
    .unwrap();
    let file = common::config::ConfigFile::load(&run.join("config.toml")).unwrap();
    let members = &file.run.population.as_ref().unwrap().members;
    for m in members {
        let from = runs.join("population-1").join(&m.checkpoint);
        let to = run.join(&m.checkpoint);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(&from, &to).unwrap();
    }
    let partners = common::population::partner_actors(&file.run, &run).unwrap();
    assert_eq!(partners.len(), members.len() * file.run.env.n_agents);
    // the checkpoint's own configuration names them the same way
    let checkpoint = Checkpoint::load(&run.join("checkpoints").join(&final_ckpt)).unwrap();
    assert_eq!(checkpoint.config.population, file.run.population);
    assert_eq!(
        common::population::partner_actors(&checkpoint.config, &run).unwrap(),
        partners
    );
}

/// The intention objective works for the population scheme too (its learners' labels are the
/// others of the slot each learner held), and a partner trained with it (a format-5 checkpoint) is
/// a partner like any other.
#[test]
fn a_population_run_trains_with_the_intention_objective_beside_a_partner_that_had_it() {
    let tmp = TempDir::new("population-intention");
    let (p1, p2) = (tmp.path.join("vanilla-1"), tmp.path.join("vanilla-2"));
    partner_run(&p1, "1");
    partner_run_with(&p2, "2", &["--intention-weight", "1"]);
    let population = format!("{},{}", p1.display(), p2.display());
    let run = tmp.path.join("population");
    // long enough for agents to end on landmarks: an episode whose agents cover none labels nothing
    let mut flags = vec!["--transport", "inproc", "--intention-weight", "1"];
    flags.extend(population_flags_for(&population, "2", "400", "400"));
    let out = train_tiny(&run, &flags);
    assert!(out.status.success(), "{}", stderr(&out));
    let c = Checkpoint::load(&run.join("checkpoints/ckpt-000000400.bin")).unwrap();
    assert_eq!(c.agents.len(), 2);
    for a in &c.agents {
        let head = a.intention.as_ref().expect("every learner has a head");
        assert!(head.head.params().iter().any(|&p| p != 0.0), "trained");
    }
}
