//! Times each product shape of an update round with matrixmultiply and with `nn::kernel`
//! (one thread, then two): `cargo run --release -p common --example gemm_shapes`.
#![allow(unsafe_code)]

/// CPU time of this process in seconds (`/proc/self/stat` utime + stime, for want of libc).
fn cpu_now() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").expect("schedstat");
    let ns: f64 = stat
        .split_whitespace()
        .next()
        .expect("runtime")
        .parse()
        .expect("a number");
    ns * 1e-9
}

use nn::kernel::{Isa, Product};
use nn::thread_pool::Pool;

struct Shape {
    name: &'static str,
    m: usize,
    k: usize,
    n: usize,
    /// (rs, cs) of A and B
    a: (isize, isize),
    b: (isize, isize),
    accumulate: bool,
}

fn main() {
    let shapes = [
        Shape {
            name: "fwd 128x18 x",
            m: 128,
            k: 18,
            n: 1024,
            a: (1, 128),
            b: (1, 69),
            accumulate: true,
        },
        Shape {
            name: "fwd 128x69",
            m: 128,
            k: 69,
            n: 1024,
            a: (1, 128),
            b: (1, 69),
            accumulate: true,
        },
        Shape {
            name: "fwd 128x128",
            m: 128,
            k: 128,
            n: 1024,
            a: (1, 128),
            b: (1, 128),
            accumulate: true,
        },
        Shape {
            name: "fwd 5x128",
            m: 5,
            k: 128,
            n: 1024,
            a: (1, 5),
            b: (1, 128),
            accumulate: true,
        },
        Shape {
            name: "fwd 1x128",
            m: 1,
            k: 128,
            n: 1024,
            a: (1, 1),
            b: (1, 128),
            accumulate: true,
        },
        Shape {
            name: "bwd W3t 128x5",
            m: 128,
            k: 5,
            n: 1024,
            a: (5, 1),
            b: (1, 5),
            accumulate: false,
        },
        Shape {
            name: "bwd W2t 128x128",
            m: 128,
            k: 128,
            n: 1024,
            a: (128, 1),
            b: (1, 128),
            accumulate: false,
        },
        Shape {
            name: "dx 5x128",
            m: 5,
            k: 128,
            n: 1024,
            a: (128, 1),
            b: (1, 128),
            accumulate: false,
        },
        Shape {
            name: "dW1 128x1024x18",
            m: 128,
            k: 1024,
            n: 18,
            a: (1, 128),
            b: (69, 1),
            accumulate: false,
        },
        Shape {
            name: "dW1c 128x1024x69",
            m: 128,
            k: 1024,
            n: 69,
            a: (1, 128),
            b: (69, 1),
            accumulate: false,
        },
        Shape {
            name: "dW2 128x1024x128",
            m: 128,
            k: 1024,
            n: 128,
            a: (1, 128),
            b: (128, 1),
            accumulate: false,
        },
        Shape {
            name: "dW3 5x1024x128",
            m: 5,
            k: 1024,
            n: 128,
            a: (1, 5),
            b: (128, 1),
            accumulate: false,
        },
    ];
    let only: Option<String> = std::env::args().nth(1);
    let pool = Pool::new(2, &[], Isa::best());
    for s in shapes
        .iter()
        .filter(|s| only.as_deref().is_none_or(|o| s.name.starts_with(o)))
    {
        let a: Vec<f32> = (0..128 * 1024)
            .map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5)
            .collect();
        let b = a.clone();
        let mut c = vec![0.0f32; 128 * 1024];
        let product = Product {
            m: s.m,
            k: s.k,
            n: s.n,
            a: a.as_ptr(),
            rsa: s.a.0,
            csa: s.a.1,
            b: b.as_ptr(),
            rsb: s.b.0,
            csb: s.b.1,
            accumulate: s.accumulate,
            bias: std::ptr::null(),
            relu: false,
            mask: std::ptr::null(),
            c: c.as_mut_ptr(),
            rsc: 1,
            csc: s.m as isize,
        };
        let flops = 2.0 * (s.m * s.k * s.n) as f64;
        // Thread CPU time, so that time the scheduler gives to other processes does not count.
        let time = |f: &dyn Fn()| {
            let reps = 200;
            f();
            let mut best = f64::INFINITY;
            for _ in 0..5 {
                let start = cpu_now();
                for _ in 0..reps {
                    f();
                }
                best = best.min((cpu_now() - start) / reps as f64);
            }
            best
        };
        let beta = if s.accumulate { 1.0 } else { 0.0 };
        // SAFETY: the buffers hold 128×1024 floats, more than any operand here reads or writes.
        let mm = time(&|| unsafe {
            matrixmultiply::sgemm(
                s.m,
                s.k,
                s.n,
                1.0,
                product.a,
                product.rsa,
                product.csa,
                product.b,
                product.rsb,
                product.csb,
                beta,
                product.c,
                product.rsc,
                product.csc,
            )
        });
        // SAFETY: as above.
        let one = time(&|| unsafe { product.run(Isa::best(), None) });
        // SAFETY: as above.
        let two = time(&|| unsafe { product.run(Isa::best(), Some(&pool)) });
        println!(
            "{:<18} mm {:7.1} us {:6.1} GF/s | ours {:7.1} us {:6.1} GF/s | 2 thr {:7.1} us",
            s.name,
            mm * 1e6,
            flops / mm / 1e9,
            one * 1e6,
            flops / one / 1e9,
            two * 1e6
        );
    }
}
