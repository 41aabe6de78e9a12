//! Benchmark of the full readout (900 fits for 3 agents) on paper-sized probes, one core:
//!
//!     cargo build --release -p evaluator --example readout_bench
//!     taskset -c 0 target/release/examples/readout_bench [EPISODES [FIGURE.png]]
//!
//! The probes come from 4000 deterministic episodes of Glorot-initialised 18→128→128→5 actors. Untrained
//! agents rarely cover a landmark, so the labels are replaced by each agent's nearest landmark at its
//! last observation: every episode is selected (the largest training sets the paper can have) and the
//! labels are readable from obs, so the fits run as long as on real data.

use analysis::probes::Feature;
use analysis::readout::{ReadoutConfig, readout};
use evaluator::probe_recording::{ProbeConfig, record};
use mpe::EnvConfig;
use nn::{Mlp, MlpShape};
use rng::{Stream, stream};

fn main() {
    let episodes: usize = std::env::args()
        .nth(1)
        .map_or(4000, |s| s.parse().expect("EPISODES is a number"));
    let mut rng = stream(1, Stream::Init, 0);
    let shape = MlpShape {
        input: 18,
        hidden: 128,
        output: 5,
    };
    let actors: Vec<Mlp> = (0..3).map(|_| Mlp::glorot(shape, &mut rng)).collect();
    let config = ProbeConfig {
        env: EnvConfig::default(),
        episodes,
        episode_len: 25,
        seed: 1,
        seating: common::seating::SeatingRule::vanilla(3),
    };
    let started = std::time::Instant::now();
    let mut probes = record(&actors, &config);
    let record_seconds = started.elapsed().as_secs_f64();
    let (n, m, steps) = (3, 3, 25);
    for e in 0..episodes {
        for j in 0..n {
            let obs = probes.feature(Feature::Obs, j);
            let o = &obs.data[(e * steps + steps - 1) * obs.dim..];
            let dist = |l: usize| o[4 + 2 * l].hypot(o[5 + 2 * l]);
            let nearest = (0..m).min_by(|&a, &b| dist(a).total_cmp(&dist(b))).unwrap();
            for l in 0..m {
                probes.final_cover[(e * n + j) * m + l] = u8::from(l == nearest);
            }
        }
    }
    let result = readout(&probes, &ReadoutConfig::default());
    let fits = result.epochs.len();
    let mean_epochs = result.epochs.iter().sum::<i64>() as f64 / fits as f64;
    println!(
        "probes: {episodes} episodes recorded in {record_seconds:.2} s; readout: {fits} fits in {:.2} s \
         (mean {mean_epochs:.1} epochs per fit)",
        result.seconds
    );
    print!("{}", result.to_text());
    if let Some(figure) = std::env::args().nth(2) {
        analysis::figures::readout_figure(&result, std::path::Path::new(&figure))
            .expect("the figure is written");
    }
}
