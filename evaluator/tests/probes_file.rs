//! Property test of the probes.npz reader (`Probes::load`, through `npz::NpzFile`): thousands of
//! mutated archives (bit flips, truncations, splices, random bytes, overwritten length fields;
//! `common::mutate`) each get an error that names the file, never a panic, never a huge allocation.

use analysis::probes::Probes;
use common::mutate::{PeakAllocator, fuzz};
use common::seating::SeatingRule;
use evaluator::probe_recording::{ProbeConfig, record};
use mpe::EnvConfig;
use nn::{Mlp, MlpShape};
use rng::{Stream, stream};

#[global_allocator]
static ALLOCATOR: PeakAllocator = PeakAllocator;

#[test]
fn mutated_probe_archives_are_refused_naming_the_file_without_a_panic() {
    let dir = std::env::temp_dir().join(format!("intentions-probes-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("probes.npz");
    let mut rng = stream(9, Stream::Init, 0);
    let shape = MlpShape {
        input: EnvConfig::default().obs_dim(),
        hidden: 8,
        output: 5,
    };
    let actors: Vec<Mlp> = (0..3).map(|_| Mlp::glorot(shape, &mut rng)).collect();
    let config = ProbeConfig {
        env: EnvConfig::default(),
        episodes: 2,
        episode_len: 25,
        seed: 4,
        seating: SeatingRule::vanilla(3),
    };
    record(&actors, &config).save(&path).unwrap();
    let valid = std::fs::read(&path).unwrap();
    assert!(Probes::load(&path).is_ok());
    let tally = fuzz("probes.npz", 6, 3000, &valid, &path, |bytes| {
        std::fs::write(&path, bytes).unwrap();
        Probes::load(&path)
    });
    // most of an archive is array data, where a flipped bit is still a valid float
    assert!(tally.errors > 1000, "{tally:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
