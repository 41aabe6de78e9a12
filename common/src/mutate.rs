//! Mutations of valid inputs, for the parsers' property tests: a file as it may arrive after a torn
//! write, a bad disk sector, a hand edit or a foreign program (bit flips, truncations, splices of its
//! own pieces, runs of random bytes, overwritten length fields).
//!
//! Seeded ([`ProjectRng`]), so a failing case is reproduced by its seed and index, which the tests
//! print. [`fuzz`] runs a parser on thousands of mutations; a test binary that uses it installs
//! [`PeakAllocator`] as its global allocator, so that a length field read as "allocate 2^60 bytes"
//! is seen.

// The allocation watch is a global allocator, which is `unsafe` by definition.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::fmt::Display;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use rand::{Rng, RngExt};

use rng::{ProjectRng, Stream, stream};

/// What one mutation did (printed when a parser panics on its result).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mutation {
    /// One bit flipped at a byte offset.
    BitFlip {
        /// The byte offset.
        at: usize,
    },
    /// The input cut to its first `len` bytes.
    Truncate {
        /// Bytes kept.
        len: usize,
    },
    /// A piece of the input copied over another place of it.
    Splice {
        /// Offset of the piece copied.
        from: usize,
        /// Offset it is written to.
        to: usize,
        /// Its length in bytes.
        len: usize,
    },
    /// A run of random bytes written at an offset.
    RandomBytes {
        /// The offset.
        at: usize,
        /// Bytes overwritten.
        len: usize,
    },
    /// Eight bytes overwritten with a large little-endian integer (a length or count field gone wrong).
    BigInteger {
        /// The offset of the eight bytes.
        at: usize,
        /// The integer written.
        value: u64,
    },
    /// A run of bytes removed.
    Delete {
        /// Offset of the first byte removed.
        at: usize,
        /// Bytes removed.
        len: usize,
    },
    /// A run of random bytes inserted.
    Insert {
        /// Offset the bytes are inserted at.
        at: usize,
        /// Bytes inserted.
        len: usize,
    },
}

/// Applies one random mutation to a copy of `input` (never empty unless `input` is).
pub fn mutate(input: &[u8], rng: &mut ProjectRng) -> (Vec<u8>, Mutation) {
    let mut out = input.to_vec();
    if out.is_empty() {
        return (out, Mutation::Truncate { len: 0 });
    }
    let n = out.len();
    let at = rng.random_range(0..n);
    let run = |rng: &mut ProjectRng| rng.random_range(1..=64.min(n));
    let mutation = match rng.random_range(0..7u32) {
        0 => {
            out[at] ^= 1 << rng.random_range(0..8u32);
            Mutation::BitFlip { at }
        }
        1 => {
            out.truncate(at);
            Mutation::Truncate { len: at }
        }
        2 => {
            let len = run(rng);
            let from = rng.random_range(0..=n - len);
            let to = rng.random_range(0..=n - len);
            out.copy_within(from..from + len, to);
            Mutation::Splice { from, to, len }
        }
        3 => {
            let len = run(rng).min(n - at);
            for b in &mut out[at..at + len] {
                *b = (rng.next_u32() & 0xff) as u8;
            }
            Mutation::RandomBytes { at, len }
        }
        4 => {
            let value = match rng.random_range(0..3u32) {
                0 => u64::MAX,
                1 => 1 << rng.random_range(20..63u32),
                _ => rng.next_u64(),
            };
            let len = 8.min(n - at);
            out[at..at + len].copy_from_slice(&value.to_le_bytes()[..len]);
            Mutation::BigInteger { at, value }
        }
        5 => {
            let len = run(rng).min(n - at);
            out.drain(at..at + len);
            Mutation::Delete { at, len }
        }
        _ => {
            let len = run(rng);
            let bytes: Vec<u8> = (0..len).map(|_| (rng.next_u32() & 0xff) as u8).collect();
            out.splice(at..at, bytes);
            Mutation::Insert { at, len }
        }
    };
    (out, mutation)
}

/// Applies between one and `max` random mutations in a row.
pub fn mutate_many(input: &[u8], max: usize, rng: &mut ProjectRng) -> (Vec<u8>, Vec<Mutation>) {
    let rounds = rng.random_range(1..=max.max(1));
    let mut bytes = input.to_vec();
    let mut done = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let (next, m) = mutate(&bytes, rng);
        bytes = next;
        done.push(m);
        if bytes.is_empty() {
            break;
        }
    }
    (bytes, done)
}

/// A global allocator that records the largest single allocation each thread asks for. Install it
/// in a test binary with `#[global_allocator] static A: PeakAllocator = PeakAllocator;`.
#[derive(Debug)]
pub struct PeakAllocator;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator; the thread-local bookkeeping
// does not allocate (a const-initialised `Cell<usize>`).
unsafe impl GlobalAlloc for PeakAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = LARGEST.try_with(|l| l.set(l.get().max(layout.size())));
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = LARGEST.try_with(|l| l.set(l.get().max(new_size)));
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// No mutated input of a few hundred kilobytes may make a parser ask for more than this at once.
pub const ALLOCATION_LIMIT: usize = 64 << 20;

/// What a parser did with the mutated inputs.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Tally {
    /// Inputs refused with an error.
    pub errors: usize,
    /// Inputs accepted (a flipped bit inside a number can leave a valid file).
    pub accepted: usize,
}

/// Feeds `cases` mutations (up to 4 in a row) of `valid` to `parse`. Panics, naming the case, when
/// `parse` panics, returns an error that does not contain `file`'s path, or asks for more than
/// [`ALLOCATION_LIMIT`] bytes at once. The calling binary must install [`PeakAllocator`].
pub fn fuzz<T, E: Display>(
    what: &str,
    seed: u64,
    cases: usize,
    valid: &[u8],
    file: &Path,
    mut parse: impl FnMut(&[u8]) -> Result<T, E>,
) -> Tally {
    LARGEST.with(|l| l.set(0));
    drop(std::hint::black_box(Vec::<u8>::with_capacity(4096)));
    assert!(
        LARGEST.with(Cell::get) >= 4096,
        "fuzz needs `#[global_allocator] static A: common::mutate::PeakAllocator = PeakAllocator;`"
    );
    let mut rng = stream(seed, Stream::Readout, 0);
    let name = file.display().to_string();
    let mut tally = Tally::default();
    for case in 0..cases {
        let (input, mutations) = mutate_many(valid, 4, &mut rng);
        LARGEST.with(|l| l.set(0));
        let outcome = catch_unwind(AssertUnwindSafe(|| parse(&input)));
        let largest = LARGEST.with(Cell::get);
        let context = || format!("{what}, seed {seed}, case {case}: {mutations:?}");
        assert!(
            largest <= ALLOCATION_LIMIT,
            "{}: one allocation of {largest} bytes",
            context()
        );
        match outcome {
            Err(_) => panic!("{}: the parser panicked", context()),
            Ok(Ok(_)) => tally.accepted += 1,
            Ok(Err(e)) => {
                let text = e.to_string();
                assert!(
                    text.contains(&name),
                    "{}: the error does not name {name}: {text}",
                    context()
                );
                tally.errors += 1;
            }
        }
    }
    tally
}

#[cfg(test)]
mod tests {
    use super::*;
    use rng::{Stream, stream};

    #[test]
    fn every_kind_of_mutation_occurs_and_most_change_the_input() {
        let input: Vec<u8> = (0..200u8).collect();
        let mut rng = stream(1, Stream::Init, 0);
        let mut kinds = std::collections::HashSet::new();
        let mut changed = 0;
        for _ in 0..1000 {
            let (out, m) = mutate(&input, &mut rng);
            kinds.insert(std::mem::discriminant(&m));
            changed += usize::from(out != input);
        }
        assert_eq!(kinds.len(), 7);
        assert!(
            changed > 900,
            "{changed} of 1000 mutations changed the input"
        );
    }
}
