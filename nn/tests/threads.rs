//! The forward and backward passes split over a pool's threads (the batch cut into column ranges,
//! independent products side by side) give every bit that one thread gives, for every request kind,
//! thread count and batch size, on every instruction set the CPU has.

use nalgebra::DMatrix;
use nn::adam::{Adam, AdamConfig, polyak};
use nn::kernel::Isa;
use nn::thread_pool::{ColumnPart, Pool, split_installed};
use nn::{Activations, Backward, BackwardScratch, InputGrad, Mlp, MlpShape};
use rng::{Stream, stream, uniform_f64};

/// Everything one forward and backward pass writes, as bits.
#[derive(Debug, PartialEq, Eq)]
struct Outputs {
    h1: Vec<u32>,
    h2: Vec<u32>,
    out: Vec<u32>,
    grads: Option<Vec<u32>>,
    input_grad: Option<Vec<u32>>,
}

fn bits(x: &[f32]) -> Vec<u32> {
    x.iter().map(|v| v.to_bits()).collect()
}

fn random(rows: usize, cols: usize, seed: u64) -> DMatrix<f32> {
    let mut rng = stream(seed, Stream::Init, 7);
    DMatrix::from_fn(rows, cols, |_, _| uniform_f64(&mut rng, -1.0, 1.0) as f32)
}

/// One pass of a network of `shape` on a random batch, in `pool` if given.
fn pass(
    shape: MlpShape,
    batch: usize,
    want_grads: bool,
    input_rows: Option<std::ops::Range<usize>>,
    pool: Option<&Pool>,
) -> Outputs {
    let net = Mlp::glorot(shape, &mut stream(3, Stream::Init, 1));
    // the critic's input is a block of rows of a bigger matrix, as in the update
    let big = random(shape.input + 4, batch, 11);
    let x = big.rows(2, shape.input);
    let d_out = random(shape.output, batch, 12);
    let mut act = Activations::new(shape, batch);
    let mut scratch = BackwardScratch::new(shape, batch);
    let mut grads = want_grads.then(|| vec![f32::NAN; shape.n_params()]);
    let mut dx = input_rows
        .as_ref()
        .map(|rows| DMatrix::from_element(rows.len(), batch, f32::NAN));
    let mut work = || {
        net.forward(&x, &mut act);
        net.backward(
            Backward {
                x: &x,
                act: &act,
                d_out: &d_out,
                grads: grads.as_deref_mut(),
                h1_grad: None,
                input_grad: input_rows
                    .clone()
                    .zip(dx.as_mut())
                    .map(|(rows, out)| InputGrad { rows, out }),
            },
            &mut scratch,
        );
    };
    match pool {
        Some(pool) => pool.install(work),
        None => work(),
    }
    Outputs {
        h1: bits(act.h1.as_slice()),
        h2: bits(act.h2.as_slice()),
        out: bits(act.out.as_slice()),
        grads: grads.as_deref().map(bits),
        input_grad: dx.as_ref().map(|m| bits(m.as_slice())),
    }
}

fn isas() -> Vec<Isa> {
    Isa::ALL.into_iter().filter(|i| i.supported()).collect()
}

#[test]
fn split_passes_give_the_bits_of_one_thread() {
    let actor = MlpShape {
        input: 18,
        hidden: 128,
        output: 5,
    };
    let critic = MlpShape {
        input: 69,
        hidden: 128,
        output: 1,
    };
    for isa in isas() {
        let pools: Vec<Pool> = [2, 3].into_iter().map(|t| Pool::new(t, &[], isa)).collect();
        for shape in [actor, critic] {
            // 1024: the run's batch; 1000 and 37: ranges that are not whole tiles; 5: too small to split
            for batch in [1024, 1000, 37, 5] {
                for (want_grads, input_rows) in [
                    (true, None),
                    (true, Some(shape.input - 5..shape.input)),
                    (false, Some(shape.input - 5..shape.input)),
                    (false, None),
                ] {
                    // the single-thread run of the same instruction set: a pool of one thread
                    let alone = Pool::new(1, &[], isa);
                    let one = pass(shape, batch, want_grads, input_rows.clone(), Some(&alone));
                    assert!(
                        one.grads
                            .iter()
                            .flatten()
                            .all(|&b| !f32::from_bits(b).is_nan())
                    );
                    for pool in &pools {
                        let split = pass(shape, batch, want_grads, input_rows.clone(), Some(pool));
                        assert_eq!(
                            split,
                            one,
                            "{isa:?}, {} threads, {shape:?}, batch {batch}, grads {want_grads}, input {input_rows:?}",
                            pool.threads()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn a_pool_joins_splits_and_broadcasts_every_task_and_reraises_a_panic() {
    let pool = Pool::new(3, &[], Isa::best());
    let (mut a, mut b) = (0, 0);
    pool.join(|| a = 1, || b = 2);
    assert_eq!((a, b), (1, 2));
    let mut m = DMatrix::<f32>::zeros(2, 50);
    pool.split_columns(50, [&mut m], |cols, [mut part]| {
        part.as_mut_slice().fill(cols.start as f32 + 1.0);
    });
    // three ranges of whole 12-column tiles: 0..12, 12..36, 36..50
    assert_eq!(m[(1, 0)], 1.0);
    assert_eq!(m[(0, 12)], 13.0);
    assert_eq!(m[(1, 49)], 37.0);
    // a flat buffer is one row: the same ranges, beside a matrix's columns
    let (mut flat, mut m) = (vec![0.0f32; 50], DMatrix::<f32>::zeros(2, 50));
    let buffers = [ColumnPart::flat(&mut flat), ColumnPart::whole(&mut m)];
    pool.split_parts(50, buffers, |cols, [mut f, mut m]| {
        assert_eq!(
            (f.as_slice().len(), m.as_slice().len()),
            (cols.len(), 2 * cols.len())
        );
        f.as_mut_slice().fill(cols.start as f32);
        m.as_mut_slice().fill(cols.end as f32);
    });
    assert_eq!((flat[11], flat[12], flat[49]), (0.0, 12.0, 36.0));
    assert_eq!((m[(1, 11)], m[(0, 12)], m[(1, 49)]), (12.0, 36.0, 50.0));
    let seen = std::sync::atomic::AtomicUsize::new(0);
    pool.broadcast(&|t| {
        seen.fetch_add(1 << t, std::sync::atomic::Ordering::SeqCst);
    });
    assert_eq!(seen.into_inner(), 0b111);
    // a worker's panic comes back to the caller, and the pool still works after it
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        pool.broadcast(&|t| assert_ne!(t, 2, "worker 2 fails"));
    }));
    assert!(caught.is_err());
    pool.join(|| a = 3, || b = 4);
    assert_eq!((a, b), (3, 4));
}

#[test]
fn split_installed_splits_inside_a_pool_from_its_minimum_and_runs_once_elsewhere() {
    let calls = |n: usize, min_n: usize, pool: Option<&Pool>| {
        let mut x = vec![0u8; n];
        let count = std::sync::atomic::AtomicUsize::new(0);
        let mut work = || {
            split_installed(n, min_n, [ColumnPart::flat(&mut x)], |cols, [mut part]| {
                assert_eq!(part.as_slice().len(), cols.len());
                part.as_mut_slice().fill(1);
                count.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            })
        };
        match pool {
            Some(pool) => pool.install(work),
            None => work(),
        }
        assert!(x.iter().all(|&v| v == 1), "every element written once");
        count.into_inner()
    };
    let pool = Pool::new(2, &[], Isa::best());
    assert_eq!(calls(5000, 4096, Some(&pool)), 2);
    assert_eq!(calls(4000, 4096, Some(&pool)), 1, "below the minimum");
    assert_eq!(calls(20, 0, Some(&pool)), 1, "fewer than two tiles");
    assert_eq!(calls(5000, 4096, None), 1, "no pool installed");
}

#[test]
fn adam_and_polyak_over_a_pool_give_the_bits_of_one_thread() {
    let n = 10_007;
    let run = |pool: Option<&Pool>| {
        let mut rng = stream(4, Stream::Init, 2);
        let mut draw = || {
            (0..n)
                .map(|_| uniform_f64(&mut rng, -1.0, 1.0) as f32)
                .collect::<Vec<_>>()
        };
        let (mut params, grads, mut target) = (draw(), draw(), draw());
        let mut adam = Adam::new(AdamConfig::default(), n);
        let mut work = || {
            for _ in 0..3 {
                adam.step(&mut params, &grads);
                polyak(&mut target, &params, 0.01);
            }
        };
        match pool {
            Some(pool) => pool.install(work),
            None => work(),
        }
        (bits(&params), bits(&target), adam)
    };
    let one = run(None);
    for threads in [2, 3] {
        assert_eq!(
            one,
            run(Some(&Pool::new(threads, &[], Isa::best()))),
            "{threads} threads"
        );
    }
}
