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
use crate::nn::Mlp;
use crate::seating::SeatingRule;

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
            path: path.join("checkpoints"),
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

/// The frozen partner networks of `run`'s population, in policy order (entry e's agent j at
/// `e·n + j`; none for the other schemes). Each checkpoint must still be the one the run started
/// with (its fingerprint) and of the run's environment and network width.
pub fn partner_actors(run: &RunConfig) -> Result<Vec<Mlp>, CommonError> {
    let Some(population) = &run.population else {
        return Ok(Vec::new());
    };
    let n = run.env.n_agents;
    let mut actors = Vec::with_capacity(population.members.len() * n);
    for member in &population.members {
        let path = &member.checkpoint;
        let bad = |problem: String| CommonError::BadFile {
            path: path.clone(),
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
        run.population = Some(population_of(std::slice::from_ref(&path), 1).unwrap());
        let actors = partner_actors(&run).unwrap();
        assert_eq!(actors.len(), 3);
        for (j, a) in actors.iter().enumerate() {
            assert_eq!(a.params(), source.agents[j].actor.params());
        }
        let mut other = source.clone();
        other.progress.steps += 1;
        other.save(&path).unwrap();
        let err = partner_actors(&run).unwrap_err().to_string();
        assert!(err.contains("changed since the run started"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
