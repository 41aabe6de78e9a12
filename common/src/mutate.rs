//! Mutations of valid inputs, for the parsers' property tests: a file as it may arrive after a torn
//! write, a bad disk sector, a hand edit or a foreign program (bit flips, truncations, splices of its
//! own pieces, runs of random bytes, overwritten length fields).
//!
//! Seeded ([`ProjectRng`]), so a failing case is reproduced by its seed and index, which the tests
//! print.

use rand::{Rng, RngExt};

use crate::rng::ProjectRng;

/// What one mutation did (printed when a parser panics on its result).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mutation {
    /// One bit flipped at a byte offset.
    BitFlip { at: usize },
    /// The input cut to its first `len` bytes.
    Truncate { len: usize },
    /// A piece of the input copied over another place of it.
    Splice { from: usize, to: usize, len: usize },
    /// A run of random bytes written at an offset.
    RandomBytes { at: usize, len: usize },
    /// Eight bytes overwritten with a large little-endian integer (a length or count field gone wrong).
    BigInteger { at: usize, value: u64 },
    /// A run of bytes removed.
    Delete { at: usize, len: usize },
    /// A run of random bytes inserted.
    Insert { at: usize, len: usize },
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream};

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
