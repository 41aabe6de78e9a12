//! `intentions bench`: environment steps per second, MADDPG update rounds, the products at the SGEMM
//! floor's shapes and the core's fma peak, on the calling thread (pin it with `taskset -c 0`). Every
//! figure is the median of `--repeats` timed repetitions; the fma peak is their best.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use common::config::{MAX_LEARNER_THREADS, RunConfig, Scheme};
use common::seating::SeatingRule;
use learner::Learner;
use learner::maddpg::{NetShapes, round_flops};
use mpe::{ACTION_DIM, EnvConfig, SimpleSpread};
use rng::{Stream, open_unit_f32, stream, uniform_f64};
use serde::Serialize;

use nn::kernel::{Isa, force_isa};

use crate::cli::{BenchArgs, BenchTarget};
use crate::fma_peak::fma_chains;

#[derive(Debug, Serialize)]
struct EnvBench {
    steps_per_second: f64,
    steps_per_repeat: u64,
}

#[derive(Debug, Serialize)]
struct UpdateBench {
    round_ms: f64,
    round_ms_min: f64,
    gflop_per_round: f64,
    gflops: f64,
}

#[derive(Debug, Serialize)]
struct GemmShape {
    shape: String,
    us: f64,
    gflops: f64,
}

#[derive(Debug, Serialize)]
struct GemmBench {
    /// Σ flops / Σ median times over the shapes.
    gflops: f64,
    results: Vec<GemmShape>,
}

#[derive(Debug, Serialize)]
struct PeakBench {
    /// The best flops per second of the repetitions, in GFLOP/s: with no memory in the loop, noise
    /// (another tenant of a virtual machine, a lower clock) can only slow it down.
    gflops: f64,
    /// Their median, in GFLOP/s.
    gflops_median: f64,
    /// The instruction set (the products' path: `--isa`, or the widest this CPU has).
    isa: String,
    /// Independent accumulators (vector registers).
    chains: usize,
}

#[derive(Debug, Serialize)]
struct BenchReport {
    /// The products' path (`--isa`, or the widest this CPU has).
    isa: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    env: Option<EnvBench>,
    #[serde(skip_serializing_if = "Option::is_none")]
    update: Option<UpdateBench>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gemm: Option<GemmBench>,
    #[serde(skip_serializing_if = "Option::is_none")]
    peak: Option<PeakBench>,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Steps with softmax-like random actions drawn beforehand, a reset every 25 steps, and every agent's
/// observation written after every step (as a rollout needs them).
fn bench_env(repeats: usize) -> EnvBench {
    let config = EnvConfig::default();
    let mut rng = stream(0, Stream::Environment, 0);
    let mut env = SimpleSpread::new(config);
    let table: Vec<f32> = (0..4096 * config.n_agents * ACTION_DIM)
        .map(|_| open_unit_f32(&mut rng))
        .collect();
    let joint = config.n_agents * ACTION_DIM;
    let mut obs = vec![0.0f32; config.n_agents * config.obs_dim()];
    let steps: u64 = 4_000_000;
    let mut rates = Vec::new();
    let mut checksum = 0.0;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        env.reset(&mut rng);
        for t in 0..steps as usize {
            let k = (t % 4096) * joint;
            env.step(&table[k..k + joint]);
            env.observe_all(&mut obs);
            if t % 25 == 24 {
                checksum += env.outcome().rewards[0];
                env.reset(&mut rng);
            }
        }
        rates.push(steps as f64 / start.elapsed().as_secs_f64());
    }
    std::hint::black_box((checksum, obs));
    EnvBench {
        steps_per_second: median(rates),
        steps_per_repeat: steps,
    }
}

/// Update rounds of the default configuration of `scheme` on a replay filled with 30 000 random
/// transitions (random permutations in the trainer blocks for the shuffle, identity otherwise).
fn bench_update(repeats: usize, scheme: Scheme, threads: usize) -> UpdateBench {
    let mut config = RunConfig::default();
    config.train.scheme = scheme;
    let rule = SeatingRule::training(&config);
    let mut learner = Learner::new(config.clone());
    learner.set_threads(threads, &[]);
    let layout = common::transition::TransitionLayout::new(&config.env);
    let mut rng = stream(0, Stream::Replay, 9);
    let mut record = vec![0.0f32; layout.len()];
    for _ in 0..30_000 {
        for x in record.iter_mut() {
            *x = uniform_f64(&mut rng, -1.0, 1.0) as f32;
        }
        for a in record[layout.actions()].chunks_exact_mut(ACTION_DIM) {
            let sum: f32 = a.iter().map(|v| v.abs()).sum();
            a.iter_mut().for_each(|v| *v = v.abs() / sum);
        }
        let mut seating = rule.fixed();
        rule.draw(&mut rng, &mut seating);
        seating.write(&mut record[layout.seating()]);
        rule.draw(&mut rng, &mut seating);
        seating.write(&mut record[layout.next_seating()]);
        // push without triggering the schedule: the bench calls the round itself
        learner.push_only(&record);
    }
    let rounds_per_repeat = 10;
    let _ = learner.update_round(); // warm-up
    let mut times = Vec::new();
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        for _ in 0..rounds_per_repeat {
            std::hint::black_box(learner.update_round());
        }
        times.push(start.elapsed().as_secs_f64() / rounds_per_repeat as f64);
    }
    let shapes = NetShapes::new(&config.env, config.maddpg.hidden);
    // round_flops counts n trainer updates; a round of this scheme runs n_trainers of them
    let updates = common::seating::n_trainers(&config) as f64 / config.env.n_agents as f64;
    let flops = updates * round_flops(shapes, config.env.n_agents, config.maddpg.batch_size);
    let min = times.iter().copied().fold(f64::INFINITY, f64::min);
    let med = median(times);
    UpdateBench {
        round_ms: med * 1e3,
        round_ms_min: min * 1e3,
        gflop_per_round: flops / 1e9,
        gflops: flops / med / 1e9,
    }
}

/// `C[m,n] = A[m,k] · B[k,n]` (A stored `k×m` when `transposed_a`), the shapes of
/// bench/reference/sgemm_rate.py, through `nn::gemm`; each the median of 30 samples of 100.
fn bench_gemm(threads: usize) -> GemmBench {
    use nalgebra::DMatrix;
    use nn::thread_pool::Pool;
    use nn::{Op, gemm};
    const SHAPES: [(&str, usize, usize, usize, bool); 6] = [
        ("fwd 1024x69 . 69x128", 1024, 69, 128, false),
        ("fwd 1024x128 . 128x128", 1024, 128, 128, false),
        ("fwd 1024x18 . 18x128", 1024, 18, 128, false),
        ("dW 69x1024 . 1024x128 (A^T)", 69, 1024, 128, true),
        ("dW 128x1024 . 1024x128 (A^T)", 128, 1024, 128, true),
        ("dX 1024x128 . 128x69", 1024, 128, 69, false),
    ];
    let pool = (threads > 1).then(|| Pool::new(threads, &[], Isa::selected()));
    let mut rng = stream(0, Stream::Replay, 11);
    let mut random =
        |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| uniform_f64(&mut rng, -1.0, 1.0) as f32);
    let (mut flops, mut seconds) = (0.0, 0.0);
    let mut results = Vec::new();
    for (name, m, k, n, transposed_a) in SHAPES {
        let (a, op_a) = if transposed_a {
            (random(k, m), Op::T)
        } else {
            (random(m, k), Op::N)
        };
        let b = random(k, n);
        let mut c = DMatrix::<f32>::zeros(m, n);
        let mut product = || gemm(1.0, &a, op_a, &b, Op::N, 0.0, &mut c);
        let mut sample = || {
            let start = Instant::now();
            for _ in 0..100 {
                product();
            }
            start.elapsed().as_secs_f64() / 100.0
        };
        let mut timed = || {
            sample();
            median((0..30).map(|_| sample()).collect())
        };
        let t = match &pool {
            Some(pool) => pool.install(timed),
            None => timed(),
        };
        let f = 2.0 * (m * k * n) as f64;
        flops += f;
        seconds += t;
        results.push(GemmShape {
            shape: name.to_string(),
            us: t * 1e6,
            gflops: f / t / 1e9,
        });
    }
    GemmBench {
        gflops: flops / seconds / 1e9,
        results,
    }
}

/// [`fma_chains`] on the products' path ([`Isa::selected`]), 10⁸ steps a repetition
/// (about 0.2 s on a 3 GHz core with two 256-bit fma units), after one warm-up; the best and the
/// median repetition.
fn bench_peak(repeats: usize) -> PeakBench {
    let isa = Isa::selected();
    let steps = 100_000_000;
    let timed = || {
        let start = Instant::now();
        let run = std::hint::black_box(fma_chains(isa, 1.0, 1.0, steps));
        (run.flops / start.elapsed().as_secs_f64(), run.chains)
    };
    let (_, chains) = timed();
    let rates: Vec<f64> = (0..repeats.max(1)).map(|_| timed().0).collect();
    PeakBench {
        gflops: rates.iter().copied().fold(0.0, f64::max) / 1e9,
        gflops_median: median(rates) / 1e9,
        isa: isa.name().to_string(),
        chains,
    }
}

/// Runs the benchmarks `args` asks for and prints their figures (JSON with `--json`); an error for a
/// `--learner-threads` out of range.
pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    if args.learner_threads == 0 || args.learner_threads > MAX_LEARNER_THREADS {
        anyhow::bail!("--learner-threads: must be between 1 and {MAX_LEARNER_THREADS}");
    }
    if let Some(isa) = args.isa {
        force_isa(isa.into()).map_err(|e| anyhow::anyhow!("--isa: {e}"))?;
    }
    let isa = Isa::selected();
    let want_env = matches!(args.target, BenchTarget::Env | BenchTarget::All);
    let want_update = matches!(args.target, BenchTarget::Update | BenchTarget::All);
    let env = want_env.then(|| bench_env(args.repeats));
    if let (Some(e), false) = (&env, args.json) {
        println!(
            "env     {:>12.0} steps/s  (median of {}, {} steps each, policy excluded)",
            e.steps_per_second, args.repeats, e.steps_per_repeat
        );
    }
    let scheme = Scheme::from(args.scheme);
    if scheme == Scheme::Population {
        anyhow::bail!("--scheme population: the update benchmark times the paper's schemes");
    }
    let update = want_update.then(|| bench_update(args.repeats, scheme, args.learner_threads));
    if let (Some(u), false) = (&update, args.json) {
        let mut config = RunConfig::default();
        config.train.scheme = scheme;
        println!(
            "update  {:>9.2} ms/round (min {:.2})  {:.3} GFLOP/round  {:.1} GFLOP/s  ({}: {} trainer updates, batch 1024, 128 units, {} thread(s), {})",
            u.round_ms,
            u.round_ms_min,
            u.gflop_per_round,
            u.gflops,
            scheme.name(),
            common::seating::n_trainers(&config),
            args.learner_threads,
            isa.name()
        );
    }
    let gemm = matches!(args.target, BenchTarget::Gemm).then(|| bench_gemm(args.learner_threads));
    if let (Some(g), false) = (&gemm, args.json) {
        for r in &g.results {
            println!(
                "gemm    {:<30} {:>8.1} us  {:>6.1} GFLOP/s",
                r.shape, r.us, r.gflops
            );
        }
        println!(
            "gemm    {:<30} {:>19.1} GFLOP/s  (Σ flops / Σ time)",
            "all six shapes", g.gflops
        );
    }
    let peak = matches!(args.target, BenchTarget::Peak).then(|| bench_peak(args.repeats));
    if let (Some(p), false) = (&peak, args.json) {
        println!(
            "peak    {:>9.1} GFLOP/s best (median {:.1}; {} fma chains in registers, {}, no memory: the ceiling of any product)",
            p.gflops, p.gflops_median, p.chains, p.isa
        );
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&BenchReport {
                isa: isa.name(),
                env,
                update,
                gemm,
                peak
            })?
        );
    }
    Ok(ExitCode::SUCCESS)
}
