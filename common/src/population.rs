//! The population scheme's frozen partners (docs/partners.md): which checkpoints a run's population
//! holds, and the actor networks they lend to the rollouts.
//!
//! A population entry e is one checkpoint; its agent j is the actor that sits in slot j when that
//! run is evaluated (`SeatingRule::evaluation(..).fixed()`: trainer j for vanilla and shuffle, the
//! one network for shared, member 0 of agent j for the ensemble). The acting policy of a population
//! run holds the L learning networks first, then network `L + e·n + j` = entry e's agent j.
//!
//! A run directory given as a population stands for the checkpoints of Fictitious Co-Play (Strouse
//! et al. 2021): the ones nearest to 1/3 and 2/3 of its training and its final one.

use std::path::{Path, PathBuf};

use crate::checkpoint::Checkpoint;
use crate::config::{PopulationConfig, PopulationMember, RunConfig};
use crate::error::{CommonError, io_error};
use crate::seating::SeatingRule;
use nn::Mlp;

/// The checkpoints `path` stands for: a checkpoint file itself; for a run directory, the ones at 1/3
/// and 2/3 of its training (the nearest saved ones) and its final one.
pub fn checkpoints_of(path: &Path) -> Result<Vec<PathBuf>, CommonError> {
    if path.is_file() {
        return Ok(vec![path.to_owned()]);
    }
    if !path.is_dir() {
        return Err(CommonError::BadFile {
            path: path.to_owned(),
            problem: "no such run directory or checkpoint file".into(),
        });
    }
    let saved = Checkpoint::list_in(path)?;
    let Some(last) = saved.last().map(|c| c.episodes) else {
        return Err(CommonError::BadFile {
            path: crate::run_dir::RunDir::new(path).checkpoints(),
            problem: "no checkpoint in this run's checkpoints folder".into(),
        });
    };
    let nearest = |target: u64| {
        saved
            .iter()
            .min_by_key(|c| c.episodes.abs_diff(target))
            .map(|c| c.path.clone())
            .expect("at least one checkpoint")
    };
    let mut out = vec![nearest(last / 3), nearest(2 * last / 3), nearest(last)];
    out.dedup();
    Ok(out)
}

/// The population of `paths` (run directories or checkpoints, see [`checkpoints_of`]) with
/// `learners` learning agents, each member named by its absolute path and fingerprinted.
pub fn population_of(paths: &[PathBuf], learners: usize) -> Result<PopulationConfig, CommonError> {
    let mut members = Vec::new();
    for path in paths {
        for checkpoint in checkpoints_of(path)? {
            let checkpoint =
                std::fs::canonicalize(&checkpoint).map_err(|e| io_error(&checkpoint, e))?;
            members.push(PopulationMember {
                fingerprint: Checkpoint::fingerprint(&checkpoint)?,
                checkpoint,
            });
        }
    }
    Ok(PopulationConfig { learners, members })
}

/// `population` with every member's checkpoint named relative to the run directory `run_dir` (which
/// exists), as run directories store them: a clone or copy of the results elsewhere still finds its
/// partners. A member on another branch of the file tree gets a `../..` path; the members of
/// [`population_of`] are canonical, and so is the run directory here.
pub fn relative_to(
    population: &PopulationConfig,
    run_dir: &Path,
) -> Result<PopulationConfig, CommonError> {
    let base = std::fs::canonicalize(run_dir).map_err(|e| io_error(run_dir, e))?;
    let members = population
        .members
        .iter()
        .map(|m| PopulationMember {
            checkpoint: relative_path(&base, &m.checkpoint),
            fingerprint: m.fingerprint,
        })
        .collect();
    Ok(PopulationConfig {
        learners: population.learners,
        members,
    })
}

/// `target` as seen from `base` (both absolute): the common prefix dropped, one `..` per remaining
/// component of `base`. A relative `target` is returned unchanged.
fn relative_path(base: &Path, target: &Path) -> PathBuf {
    if target.is_relative() {
        return target.to_owned();
    }
    let (b, t): (Vec<_>, Vec<_>) = (base.components().collect(), target.components().collect());
    let common = b.iter().zip(&t).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    t[common..].iter().for_each(|c| out.push(c));
    out
}

/// Where member `checkpoint` of the run in `run_dir` is: relative paths are the run directory's
/// (what runs store), absolute ones (runs made before) are taken as they are.
pub fn member_path(run_dir: &Path, checkpoint: &Path) -> PathBuf {
    if checkpoint.is_absolute() {
        checkpoint.to_owned()
    } else {
        run_dir.join(checkpoint)
    }
}

/// The frozen partner networks of `run`'s population, in policy order (entry e's agent j at
/// `e·n + j`; none for the other schemes), its members found from the run directory `run_dir`
/// ([`member_path`]). Each checkpoint must still be the one the run started with (its fingerprint)
/// and of the run's environment and network width.
pub fn partner_actors(run: &RunConfig, run_dir: &Path) -> Result<Vec<Mlp>, CommonError> {
    let Some(population) = &run.population else {
        return Ok(Vec::new());
    };
    let n = run.env.n_agents;
    let mut actors = Vec::with_capacity(population.members.len() * n);
    for member in &population.members {
        let path = &member_path(run_dir, &member.checkpoint);
        let bad = |problem: String| CommonError::BadFile {
            path: path.to_owned(),
            problem,
        };
        if Checkpoint::fingerprint(path)? != member.fingerprint {
            return Err(bad(
                "this population member changed since the run started (its checksum differs)"
                    .into(),
            ));
        }
        let checkpoint = Checkpoint::load(path)?;
        let theirs = &checkpoint.config;
        if theirs.env != run.env {
            return Err(bad(format!(
                "a partner of another environment ({:?}; this run: {:?})",
                theirs.env, run.env
            )));
        }
        if theirs.maddpg.hidden != run.maddpg.hidden {
            return Err(bad(format!(
                "a partner of {} hidden units; this run's networks have {}",
                theirs.maddpg.hidden, run.maddpg.hidden
            )));
        }
        let seats = SeatingRule::evaluation(theirs).fixed();
        for j in 0..n {
            actors.push(checkpoint.agents[seats.trainer[j]].actor.clone());
        }
    }
    Ok(actors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::small_checkpoint;

    #[test]
    fn a_run_directory_stands_for_its_checkpoints_at_a_third_two_thirds_and_the_end() {
        let dir = std::env::temp_dir().join(format!("population-{}", std::process::id()));
        let ckpts = dir.join("checkpoints");
        std::fs::create_dir_all(&ckpts).unwrap();
        for e in [1000u64, 2000, 3000, 4000, 5000, 6000] {
            std::fs::write(ckpts.join(Checkpoint::file_name(e)), b"x").unwrap();
        }
        let names: Vec<String> = checkpoints_of(&dir)
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [2000u64, 4000, 6000].map(Checkpoint::file_name).to_vec()
        );
        assert!(checkpoints_of(&dir.join("missing")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn partners_are_the_agents_each_slot_had_and_a_changed_member_is_refused() {
        let dir = std::env::temp_dir().join(format!("population-p-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let source = small_checkpoint(RunConfig::default(), 4, 7);
        let path = dir.join(Checkpoint::file_name(3));
        source.save(&path).unwrap();
        let mut run = source.config.clone();
        run.train.scheme = crate::config::Scheme::Population;
        let absolute = population_of(std::slice::from_ref(&path), 1).unwrap();
        // stored relative to a run directory beside the checkpoint's folder
        let run_dir = dir.join("runs").join("population-1");
        std::fs::create_dir_all(&run_dir).unwrap();
        let relative = relative_to(&absolute, &run_dir).unwrap();
        assert_eq!(
            relative.members[0].checkpoint,
            Path::new("../..").join(Checkpoint::file_name(3))
        );
        run.population = Some(relative);
        let actors = partner_actors(&run, &run_dir).unwrap();
        // an absolute member (runs made before) is found from anywhere
        let mut old = run.clone();
        old.population = Some(absolute);
        assert_eq!(partner_actors(&old, Path::new("/")).unwrap(), actors);
        assert_eq!(actors.len(), 3);
        for (j, a) in actors.iter().enumerate() {
            assert_eq!(a.params(), source.agents[j].actor.params());
        }
        let mut other = source.clone();
        other.progress.steps += 1;
        other.save(&path).unwrap();
        let err = partner_actors(&run, &run_dir).unwrap_err().to_string();
        assert!(err.contains("changed since the run started"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_path_relative_to_a_base_climbs_to_the_common_prefix() {
        let rel = |b: &str, t: &str| relative_path(Path::new(b), Path::new(t));
        assert_eq!(
            rel("/r/runs/p-1", "/r/runs/v-6/c/x.bin"),
            Path::new("../v-6/c/x.bin")
        );
        assert_eq!(
            rel("/r/runs/p-1", "/r/runs/p-1/c/x.bin"),
            Path::new("c/x.bin")
        );
        assert_eq!(rel("/a/b", "/c/x.bin"), Path::new("../../c/x.bin"));
        assert_eq!(
            rel("/a/b", "already/relative"),
            Path::new("already/relative")
        );
        assert_eq!(
            member_path(Path::new("/r/p-1"), Path::new("../v-6")),
            Path::new("/r/p-1/../v-6")
        );
        assert_eq!(
            member_path(Path::new("/r/p-1"), Path::new("/abs")),
            Path::new("/abs")
        );
    }
}
