//! Independent tasks shared by a few threads: each thread takes the next task not yet taken, so a
//! slow task does not hold up the others, and the results come back in task order whatever the
//! number of threads or the order in which they finish.
//!
//! ```text
//! results[k] = work(k)      k = 0..count, computed by min(threads, count) threads (at least 1)
//! ```

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `work(k)` for every task k in `0..count`, on up to `threads` threads (at least one), in task
/// order; `progress(done, count)` is called after each task with the number finished so far.
///
/// A panic in `work` is a bug: it propagates to the caller once the threads have stopped.
pub fn share_work<T: Send>(
    count: usize,
    threads: usize,
    work: impl Fn(usize) -> T + Sync,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..count).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1).min(count) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= count {
                        break;
                    }
                    let result = work(k);
                    results.lock().expect("no thread panics holding it")[k] = Some(result);
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, count);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("no thread panicked")
        .into_iter()
        .map(|r| r.expect("every task was taken"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_results_come_in_task_order_whatever_the_number_of_threads() {
        let expected: Vec<u64> = (0..37u64).map(|k| k * k + 1).collect();
        for threads in [0, 1, 2, 5, 64] {
            let got = share_work(37, threads, |k| (k as u64) * (k as u64) + 1, &|_, _| {});
            assert_eq!(got, expected, "{threads} threads");
        }
        assert!(share_work(0, 3, |k| k, &|_, _| {}).is_empty());
    }

    #[test]
    fn progress_is_reported_once_per_task_up_to_the_count() {
        let calls = Mutex::new(Vec::new());
        share_work(9, 3, |k| k, &|done, total| {
            calls.lock().unwrap().push((done, total))
        });
        let mut calls = calls.into_inner().unwrap();
        calls.sort_unstable();
        assert_eq!(calls, (1..=9).map(|d| (d, 9)).collect::<Vec<_>>());
    }
}
