//! The thread pool of the products and the networks' passes.
//!
//! [`Pool`] splits a product's output columns into contiguous, equal ranges of whole [`NR`]-column
//! tiles, one per thread; a range's elements are computed exactly as by one thread, so the result does
//! not depend on the thread count. The split depends only on n and the thread count, never on timing.
//! The pool also runs whole pieces of work side by side ([`Pool::broadcast`], [`Pool::join`],
//! [`Pool::split_columns`]): the networks' passes use it to cut the batch into column ranges and to
//! compute independent products at once (`Mlp::forward`, `Mlp::backward`), again without changing any
//! element's operations. A thread inside [`Pool::install`] sends its products to the pool
//! ([`with_installed`]), and its element-wise passes ([`split_installed`]: Adam, Polyak averaging,
//! the learner's gather of the minibatch), so that little of an update round runs on one thread.
#![allow(unsafe_code)]

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use nalgebra::DMatrix;

use crate::kernel::{Isa, NR, Product, run_part};

thread_local! {
    /// The pool [`Product::run_here`] splits over, set by [`Pool::install`] (null: none).
    static INSTALLED: Cell<*const Pool> = const { Cell::new(std::ptr::null()) };
}

/// Worker threads that share the products of the thread that [installs](Pool::install) them.
///
/// A product's output columns (in the orientation it is computed in) are cut into `threads`
/// contiguous ranges of whole [`NR`]-column tiles, as equal as possible; the calling thread computes
/// the first range and worker t the range t. The same threads run [`Pool::broadcast`]'s calls. Workers
/// spin briefly between jobs and then sleep, so an idle pool costs nothing.
#[derive(Debug)]
pub struct Pool {
    isa: Isa,
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

#[derive(Debug)]
struct Shared {
    /// The job of the current generation (read by the workers after they see `generation` change).
    job: Mutex<Option<Job>>,
    generation: AtomicUsize,
    /// Workers that finished the current generation's range.
    done: AtomicUsize,
    sleepers: AtomicUsize,
    wake: Condvar,
    sleep_lock: Mutex<()>,
    stop: AtomicBool,
    /// A worker's call of the current generation panicked (re-raised by the dispatching thread).
    panicked: AtomicBool,
    /// A broadcast is running (a second one at the same time would corrupt the first).
    busy: AtomicBool,
}

#[derive(Debug, Clone, Copy)]
struct Job {
    work: Work,
    threads: usize,
}

/// What the threads of one generation do.
#[derive(Clone, Copy)]
enum Work {
    /// Each thread its column range of one product.
    Product {
        isa: Isa,
        product: Product,
        /// A, packed.
        a: *const f32,
    },
    /// Each thread t calls `f(t)` ([`Pool::broadcast`]); the lifetime is erased, the dispatching
    /// thread keeps the closure alive until every worker is done.
    Call(*const (dyn Fn(usize) + Sync + 'static)),
}

impl std::fmt::Debug for Work {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Work::Product { isa, product, .. } => f
                .debug_struct("Product")
                .field("isa", isa)
                .field("product", product)
                .finish_non_exhaustive(),
            Work::Call(_) => f.write_str("Call"),
        }
    }
}

// SAFETY: see `Product`; the dispatching thread waits for every worker before the pointers can die,
// and a `Call`'s closure is `Sync`.
unsafe impl Send for Job {}

/// Columns `[start, end)` of part `t` of `threads`, in whole tiles of [`NR`] columns.
fn part(n: usize, t: usize, threads: usize) -> std::ops::Range<usize> {
    let tiles = n.div_ceil(NR);
    let at = |t: usize| (tiles * t / threads * NR).min(n);
    at(t)..at(t + 1)
}

impl Pool {
    /// `threads` threads in all (the caller's plus `threads − 1` workers), workers pinned to
    /// `cores[1..]` when `cores` is given (the caller pins itself), running products with `isa`.
    ///
    /// Panics if `isa` is not supported (a bug: callers pass [`Isa::best`] or a checked one).
    pub fn new(threads: usize, cores: &[usize], isa: Isa) -> Self {
        assert!(isa.supported(), "{isa:?} is not supported by this CPU");
        let shared = Arc::new(Shared {
            job: Mutex::new(None),
            generation: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            sleepers: AtomicUsize::new(0),
            wake: Condvar::new(),
            sleep_lock: Mutex::new(()),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            busy: AtomicBool::new(false),
        });
        let workers = (1..threads.max(1))
            .map(|t| {
                let shared = Arc::clone(&shared);
                let core = cores.get(t).copied();
                std::thread::Builder::new()
                    .name(format!("gemm-{t}"))
                    .spawn(move || {
                        if let Some(id) = core {
                            core_affinity::set_for_current(core_affinity::CoreId { id });
                        }
                        worker(&shared, t);
                    })
                    .expect("spawning a gemm worker thread")
            })
            .collect();
        Self {
            isa,
            shared,
            workers,
        }
    }

    /// Threads a product is split over: the workers and the calling thread.
    /// The instruction set of the products it runs.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Threads of the pool, the calling thread included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `f` with every product of this thread split over the pool.
    pub fn install<R>(&self, f: impl FnOnce() -> R) -> R {
        struct Restore(*const Pool);
        impl Drop for Restore {
            fn drop(&mut self) {
                INSTALLED.with(|p| p.set(self.0));
            }
        }
        let _restore = Restore(INSTALLED.with(|p| p.replace(self)));
        f()
    }

    /// Runs the tiles of `p` over all threads and returns when all are done.
    /// Computes `p` with its output columns cut over the pool's threads (`a`: A packed for `isa`).
    pub(crate) fn split(&self, isa: Isa, p: Product, a: *const f32) {
        let threads = self.threads();
        self.dispatch(Work::Product { isa, product: p, a });
        // SAFETY: the caller's product; part 0 is disjoint from the workers' parts.
        unsafe { run_part(isa, p.columns(part(p.n, 0, threads)), a) };
        self.wait();
    }

    /// Calls `f(t)` on thread t for every t in `0..threads()` (the calling thread is 0) and returns when
    /// all calls have returned. Inside `f` no product is split again (each runs on the thread that
    /// calls it), so `f` may compute products. A panic in any call is raised here, after all calls
    /// have ended.
    pub fn broadcast(&self, f: &(dyn Fn(usize) + Sync)) {
        // SAFETY: only the lifetime is erased; `wait` below returns only after every worker has
        // finished its call, and the workers never touch the pointer after counting themselves done.
        let erased: *const (dyn Fn(usize) + Sync + 'static) = unsafe {
            std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), *const (dyn Fn(usize) + Sync)>(
                f,
            )
        };
        assert!(
            !self.shared.busy.swap(true, Ordering::SeqCst),
            "a pool's broadcast was called from inside one of its calls, or from two threads at once"
        );
        self.dispatch(Work::Call(erased));
        let own = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _alone = Uninstalled::new();
            f(0)
        }));
        self.wait();
        self.shared.busy.store(false, Ordering::SeqCst);
        if let Err(payload) = own {
            std::panic::resume_unwind(payload);
        }
        if self.shared.panicked.swap(false, Ordering::SeqCst) {
            panic!("a thread of the learner's pool panicked");
        }
    }

    /// Runs `a` on this thread and `b` on the first worker (one after the other without workers), as
    /// [`Self::broadcast`]. Which thread runs a task never changes its result.
    pub fn join(&self, a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
        if self.threads() < 2 {
            a();
            b();
            return;
        }
        let (a, b) = (Mutex::new(Some(a)), Mutex::new(Some(b)));
        self.broadcast(&|t| match t {
            0 => {
                let task = a.lock().unwrap_or_else(|e| e.into_inner()).take();
                task.into_iter().for_each(|f| f());
            }
            1 => {
                let task = b.lock().unwrap_or_else(|e| e.into_inner()).take();
                task.into_iter().for_each(|f| f());
            }
            _ => {}
        });
    }

    /// Cuts the `n` columns of each of `buffers` (column-major, `n` columns each) into one range per
    /// thread ([`thread_part`]) and calls `f(range, parts)` on thread t with the columns `range` of
    /// every buffer, as [`Self::broadcast`].
    pub fn split_columns<T: nalgebra::Scalar + Send + Sync, const N: usize>(
        &self,
        n: usize,
        buffers: [&mut DMatrix<T>; N],
        f: impl Fn(std::ops::Range<usize>, [ColumnPart<'_, T>; N]) + Sync,
    ) {
        // (`split_parts` checks that each holds n columns)
        self.split_parts(n, buffers.map(ColumnPart::whole), f);
    }

    /// [`Self::split_columns`] on buffers given as [`ColumnPart`]s of `n` columns each (a flat
    /// slice is a buffer of one row: [`ColumnPart::flat`]).
    pub fn split_parts<T: Send + Sync, const N: usize>(
        &self,
        n: usize,
        buffers: [ColumnPart<'_, T>; N],
        f: impl Fn(std::ops::Range<usize>, [ColumnPart<'_, T>; N]) + Sync,
    ) {
        let shapes = columns_of(n, &buffers);
        let ptrs = buffers.map(|b| SendPtr(b.data.as_mut_ptr()));
        let threads = self.threads();
        self.broadcast(&|t| {
            let cols = part(n, t, threads);
            let parts = std::array::from_fn(|i| {
                let rows = shapes[i];
                let ptrs = &ptrs;
                // SAFETY: buffer i holds `rows · n` elements and is borrowed mutably for the whole
                // broadcast; `part` gives every thread disjoint columns, so no two threads alias.
                let data = unsafe {
                    std::slice::from_raw_parts_mut(
                        ptrs[i].0.add(rows * cols.start),
                        rows * cols.len(),
                    )
                };
                ColumnPart { data, rows }
            });
            f(cols.clone(), parts)
        });
    }

    /// Starts a generation: publishes the job and wakes sleeping workers.
    fn dispatch(&self, work: Work) {
        let shared = &*self.shared;
        *shared.job.lock().expect("gemm job lock") = Some(Job {
            work,
            threads: self.threads(),
        });
        shared.done.store(0, Ordering::SeqCst);
        shared.generation.fetch_add(1, Ordering::SeqCst);
        if shared.sleepers.load(Ordering::SeqCst) > 0 {
            let _guard = shared.sleep_lock.lock().expect("gemm sleep lock");
            shared.wake.notify_all();
        }
    }

    /// Waits until every worker has finished the current generation.
    fn wait(&self) {
        let shared = &*self.shared;
        let threads = self.threads();
        // Spin (a part takes tens of µs), then give the core away in case a worker was preempted.
        let mut spins = 0;
        while shared.done.load(Ordering::Acquire) < threads - 1 {
            spins += 1;
            if spins < YIELD_AFTER {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// A raw pointer that may cross threads (its users keep the accesses disjoint).
struct SendPtr<P>(*mut P);
// SAFETY: see `Pool::split_columns`: each thread dereferences its own elements only.
unsafe impl<P: Send> Sync for SendPtr<P> {}

/// Some whole columns of a column-major matrix (a flat slice: of one row), for one thread of
/// [`Pool::split_columns`] and [`Pool::split_parts`].
#[derive(Debug)]
pub struct ColumnPart<'a, T> {
    data: &'a mut [T],
    rows: usize,
}

impl<'a, T: nalgebra::Scalar> ColumnPart<'a, T> {
    /// All columns of `m` (the single part of a pass on one thread).
    pub fn whole(m: &'a mut DMatrix<T>) -> Self {
        let rows = m.nrows();
        Self {
            data: m.as_mut_slice(),
            rows,
        }
    }

    /// The columns as a matrix view.
    pub fn view(&self) -> nalgebra::DMatrixView<'_, T> {
        nalgebra::DMatrixView::from_slice(self.data, self.rows, self.data.len() / self.rows.max(1))
    }

    /// The columns as a mutable matrix view.
    pub fn view_mut(&mut self) -> nalgebra::DMatrixViewMut<'_, T> {
        let cols = self.data.len() / self.rows.max(1);
        nalgebra::DMatrixViewMut::from_slice(self.data, self.rows, cols)
    }
}

impl<'a, T> ColumnPart<'a, T> {
    /// A flat slice as a matrix of one row: each element a column.
    pub fn flat(data: &'a mut [T]) -> Self {
        Self { data, rows: 1 }
    }

    /// The elements, column after column.
    pub fn as_slice(&self) -> &[T] {
        self.data
    }

    /// The elements, column after column, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        self.data
    }
}

/// While alive, this thread's products run on it alone (the installed pool is set aside).
struct Uninstalled(*const Pool);

impl Uninstalled {
    fn new() -> Self {
        Self(INSTALLED.with(|p| p.replace(std::ptr::null())))
    }
}

impl Drop for Uninstalled {
    fn drop(&mut self) {
        INSTALLED.with(|p| p.set(self.0));
    }
}

/// Calls `f` with the pool this thread is inside [`Pool::install`] of, if any (none inside a
/// [`Pool::broadcast`]: work there is already split).
pub fn with_installed<R>(f: impl FnOnce(Option<&Pool>) -> R) -> R {
    let pool = INSTALLED.with(Cell::get);
    // SAFETY: `install` keeps the pool alive while the pointer is set, and `f` cannot outlive this call.
    f(unsafe { pool.as_ref() })
}

/// Calls `f(range, parts)` as [`Pool::split_parts`] over the pool this thread is inside
/// [`Pool::install`] of when it has several threads and `n ≥ min_n`, else once with all `n` columns
/// (on this thread). Where each column is computed never changes its bits, so `f` must compute each
/// column from that column's inputs alone.
pub fn split_installed<T: Send + Sync, const N: usize>(
    n: usize,
    min_n: usize,
    buffers: [ColumnPart<'_, T>; N],
    f: impl Fn(std::ops::Range<usize>, [ColumnPart<'_, T>; N]) + Sync,
) {
    with_installed(
        |pool| match pool.filter(|p| p.threads() > 1 && n >= min_n.max(2 * NR)) {
            Some(pool) => pool.split_parts(n, buffers, f),
            None => {
                columns_of(n, &buffers);
                f(0..n, buffers)
            }
        },
    );
}

/// The rows of each buffer; panics unless each holds `n` whole columns (a bug of the caller).
fn columns_of<T, const N: usize>(n: usize, buffers: &[ColumnPart<'_, T>; N]) -> [usize; N] {
    buffers.each_ref().map(|b| {
        assert_eq!(b.data.len(), b.rows * n, "every buffer has the {n} columns");
        b.rows
    })
}

/// Part `t` of `threads` of `0..n`, in whole blocks of [`NR`], as equal as possible: the ranges the
/// pool's threads take (of a product's columns, or of a batch).
pub fn thread_part(n: usize, t: usize, threads: usize) -> std::ops::Range<usize> {
    part(n, t, threads)
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.generation.fetch_add(1, Ordering::SeqCst);
        {
            let _guard = self.shared.sleep_lock.lock().expect("gemm sleep lock");
            self.shared.wake.notify_all();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// Waits this long (iterations) for the next product before going to sleep.
const SPINS: usize = 1 << 16;
/// Spin iterations of a wait before it yields the core on each further iteration.
const YIELD_AFTER: usize = 1 << 12;

fn worker(shared: &Shared, t: usize) {
    let mut seen = 0;
    loop {
        let mut spins = 0;
        while shared.generation.load(Ordering::SeqCst) == seen {
            if spins < SPINS {
                spins += 1;
                if spins < YIELD_AFTER {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
                continue;
            }
            let guard = shared.sleep_lock.lock().expect("gemm sleep lock");
            shared.sleepers.fetch_add(1, Ordering::SeqCst);
            let _guard = shared
                .wake
                .wait_while(guard, |_| shared.generation.load(Ordering::SeqCst) == seen)
                .expect("gemm sleep lock");
            shared.sleepers.fetch_sub(1, Ordering::SeqCst);
        }
        seen = shared.generation.load(Ordering::SeqCst);
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        let job = shared
            .job
            .lock()
            .expect("gemm job lock")
            .expect("a job for this generation");
        match job.work {
            Work::Product { isa, product, a } => {
                // SAFETY: the dispatching thread keeps the matrices alive until `done` counts this
                // worker; the range is disjoint from every other thread's.
                unsafe { run_part(isa, product.columns(part(product.n, t, job.threads)), a) };
            }
            Work::Call(f) => {
                // SAFETY: the dispatching thread keeps the closure alive until `done` counts us.
                let f = unsafe { &*f };
                if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(t))).is_err() {
                    shared.panicked.store(true, Ordering::SeqCst);
                }
            }
        }
        shared.done.fetch_add(1, Ordering::Release);
    }
}
