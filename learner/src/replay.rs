//! The replay buffer of reference §2.4: a FIFO ring of joint transitions with capacity 1e6.
//!
//! The reference keeps one buffer per agent and appends to all of them in lock-step, so index t is the
//! same time step in every buffer, and an agent's update reads its own fresh indices from all of them.
//! One ring of whole records (see `common::transition`) is the same thing with the agents side by side:
//! sampling index t of "agent j's buffer" reads agent j's chunks of record t. The record's
//! `[obs | actions]` prefix is exactly one column of the critic's input, so a batch is gathered with two
//! copies per sample.
//!
//! **Final landmarks** (the intention objective, `common::transition`): a record arrives with its
//! episode's final landmarks only at the episode's last step. The ring remembers, per source (an
//! actor: its batches arrive in order), where the records of the episode under way went, and writes
//! the labels into all of them when the last one arrives, before any update can sample them (rounds
//! fall on episode ends in lockstep). A record whose episode never ended here (a free-running actor
//! stopped mid-episode, or the ring overwrote it first) keeps [`LANDMARK_PENDING`], which the loss
//! treats as unlabelled. Saved buffers keep what they hold; the episodes pending at a save are not
//! resumed (a resumed actor starts a fresh episode), so they stay pending.

use std::io::{Read, Write};
use std::path::Path;

use common::error::{CommonError, io_error};
use common::transition::{LANDMARK_PENDING, TransitionLayout};
use rand::Rng;
use rng::below;

const REPLAY_MAGIC: &[u8; 8] = b"INTRPLY1";
/// Magic and the five u64 fields of [`Replay::save`].
const REPLAY_HEADER_LEN: usize = 48;

/// The fields of a saved buffer's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct SavedHeader {
    episodes: u64,
    record_len: usize,
    capacity: usize,
    len: usize,
    next: usize,
}

impl SavedHeader {
    fn parse(bytes: &[u8], path: &Path) -> Result<Self, CommonError> {
        if bytes.len() < REPLAY_HEADER_LEN || &bytes[..8] != REPLAY_MAGIC {
            return Err(CommonError::BadFile {
                path: path.to_owned(),
                problem: "not a saved replay buffer".into(),
            });
        }
        let field = |i: usize| u64::from_le_bytes(bytes[8 + 8 * i..16 + 8 * i].try_into().unwrap());
        Ok(Self {
            episodes: field(0),
            record_len: field(1) as usize,
            capacity: field(2) as usize,
            len: field(3) as usize,
            next: field(4) as usize,
        })
    }
}

/// A ring buffer of transition records.
#[derive(Debug, Clone)]
pub struct Replay {
    layout: TransitionLayout,
    capacity: usize,
    data: Vec<f32>,
    len: usize,
    next: usize,
    /// Records pushed since the buffer was made or loaded; record s of them is at slot
    /// `(base + s) % capacity`.
    pushed: u64,
    /// The slot of pushed record 0 (`next` when loaded).
    base: usize,
    /// Per source, the push counts of its episode under way whose final landmarks are pending.
    pending: Vec<Vec<u64>>,
}

impl Replay {
    /// An empty ring of at most `capacity` (> 0) records of `layout` (reference §2.4: 10⁶); memory
    /// grows as it fills.
    pub fn new(layout: TransitionLayout, capacity: usize) -> Self {
        assert!(capacity > 0);
        Self {
            layout,
            capacity,
            data: Vec::new(),
            len: 0,
            next: 0,
            pushed: 0,
            base: 0,
            pending: Vec::new(),
        }
    }

    /// The layout of its records.
    pub fn layout(&self) -> TransitionLayout {
        self.layout
    }

    /// Records held, at most the capacity.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no record is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends one record of source 0 ([`Self::push_from`]).
    pub fn push(&mut self, record: &[f32]) {
        self.push_from(0, record);
    }

    /// Appends one record of `source` (an actor id), overwriting the oldest once full; with final
    /// landmarks, a record that ends an episode labels the pending records of its source's episode.
    pub fn push_from(&mut self, source: usize, record: &[f32]) {
        if self.layout.final_landmarks {
            self.label_episode(source, record);
        }
        self.push_record(record);
    }

    /// Writes the final landmarks of `record` into its source's pending records, or adds the record
    /// (about to be pushed) to them when its own are pending.
    fn label_episode(&mut self, source: usize, record: &[f32]) {
        if self.pending.len() <= source {
            self.pending.resize(source + 1, Vec::new());
        }
        let labels = self.layout.final_landmarks();
        if record[labels.start] == LANDMARK_PENDING {
            self.pending[source].push(self.pushed);
            return;
        }
        let n = self.layout.len();
        for s in self.pending[source].drain(..) {
            // still held: fewer than `capacity` records pushed after it
            if self.pushed - s <= self.capacity as u64 {
                let slot = (self.base + s as usize) % self.capacity;
                let at = slot * n;
                self.data[at + labels.start..at + labels.end]
                    .copy_from_slice(&record[labels.clone()]);
            }
        }
    }

    /// Appends one record, overwriting the oldest once full.
    fn push_record(&mut self, record: &[f32]) {
        let n = self.layout.len();
        assert_eq!(record.len(), n, "record length");
        self.pushed += 1;
        if self.len < self.capacity {
            // grow as filled, so a short run does not reserve the whole capacity up front
            self.data.extend_from_slice(record);
            self.len += 1;
        } else {
            self.data[self.next * n..(self.next + 1) * n].copy_from_slice(record);
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// Record `i` (0 = the slot written first, in storage order; sampling is uniform so order is moot).
    pub fn record(&self, i: usize) -> &[f32] {
        let n = self.layout.len();
        &self.data[i * n..(i + 1) * n]
    }

    /// Writes the buffer (at a stop, and with `--checkpoint-replay` beside every checkpoint): magic,
    /// then u64 LE fields (episodes, record length, capacity, len, next), then the records as f32 LE.
    /// `episodes` stamps it with the checkpoint it belongs to. Atomic, like checkpoints.
    pub fn save(&self, path: &Path, episodes: u64) -> Result<(), CommonError> {
        let mut bytes = Vec::with_capacity(REPLAY_HEADER_LEN + self.data.len() * 4);
        bytes.write_all(REPLAY_MAGIC).expect("in memory");
        for v in [
            episodes,
            self.layout.len() as u64,
            self.capacity as u64,
            self.len as u64,
            self.next as u64,
        ] {
            bytes.write_all(&v.to_le_bytes()).expect("in memory");
        }
        for x in &self.data {
            bytes.write_all(&x.to_le_bytes()).expect("in memory");
        }
        common::fsutil::write_atomic(path, &bytes)
    }

    /// The episode stamp of the buffer saved at `path` (only its header is read), or `None` when there
    /// is no such file.
    pub fn saved_episodes(path: &Path) -> Result<Option<u64>, CommonError> {
        let mut file = match std::fs::File::open(path) {
            Ok(file) => file,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io_error(path, e)),
        };
        let mut header = Vec::with_capacity(REPLAY_HEADER_LEN);
        Read::take(&mut file, REPLAY_HEADER_LEN as u64)
            .read_to_end(&mut header)
            .map_err(|e| io_error(path, e))?;
        Ok(Some(SavedHeader::parse(&header, path)?.episodes))
    }

    /// Reads a buffer written by [`Self::save`] for the checkpoint of `episodes` episodes.
    pub fn load(path: &Path, layout: TransitionLayout, episodes: u64) -> Result<Self, CommonError> {
        let bad = |problem: String| CommonError::BadFile {
            path: path.to_owned(),
            problem,
        };
        let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
        let SavedHeader {
            episodes: saved_episodes,
            record_len,
            capacity,
            len,
            next,
        } = SavedHeader::parse(&bytes, path)?;
        if saved_episodes != episodes {
            return Err(bad(format!(
                "saved after {saved_episodes} episodes, the checkpoint is at {episodes}"
            )));
        }
        if record_len != layout.len() || len > capacity || next >= capacity.max(1) {
            return Err(bad("layout or counters do not match this run".into()));
        }
        let payload = &bytes[REPLAY_HEADER_LEN..];
        if payload.len() != len * record_len * 4 {
            return Err(bad("truncated".into()));
        }
        let data = payload
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        Ok(Self {
            layout,
            capacity,
            data,
            len,
            next,
            pushed: 0,
            base: next,
            pending: Vec::new(),
        })
    }

    /// `batch` indices uniform on 0..len with replacement (Python's `random.randint(0, len − 1)`).
    pub fn sample_indices(&self, rng: &mut impl Rng, out: &mut Vec<usize>, batch: usize) {
        assert!(self.len > 0, "sampling from an empty buffer");
        out.clear();
        out.extend((0..batch).map(|_| below(rng, self.len)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mpe::EnvConfig;
    use rng::{Stream, stream};

    #[test]
    fn the_ring_overwrites_the_oldest_record_once_full() {
        let layout = TransitionLayout::new(&EnvConfig::default());
        let mut replay = Replay::new(layout, 3);
        for v in 0..5 {
            replay.push(&vec![v as f32; layout.len()]);
        }
        assert_eq!(replay.len(), 3);
        let firsts: Vec<f32> = (0..3).map(|i| replay.record(i)[0]).collect();
        assert_eq!(firsts, vec![3.0, 4.0, 2.0]);
        let mut idx = Vec::new();
        replay.sample_indices(&mut stream(1, Stream::Replay, 0), &mut idx, 1000);
        assert!(idx.iter().all(|&i| i < 3));
        assert!((0..3).all(|i| idx.contains(&i)));
    }

    /// A record of `layout` whose first float is `tag` and whose final landmarks are `finals`.
    fn labelled(layout: TransitionLayout, tag: f32, finals: [f32; 3]) -> Vec<f32> {
        let mut r = vec![tag; layout.len()];
        r[layout.final_landmarks()].copy_from_slice(&finals);
        r
    }

    #[test]
    fn an_episodes_last_record_labels_the_records_of_its_own_source_only() {
        let layout = TransitionLayout {
            final_landmarks: true,
            ..TransitionLayout::new(&EnvConfig::default())
        };
        let pending = [LANDMARK_PENDING; 3];
        let mut replay = Replay::new(layout, 8);
        // sources 0 and 1 interleaved; source 0's episode ends first
        replay.push_from(0, &labelled(layout, 0.0, pending));
        replay.push_from(1, &labelled(layout, 1.0, pending));
        replay.push_from(0, &labelled(layout, 2.0, pending));
        replay.push_from(0, &labelled(layout, 3.0, [2.0, 0.0, -2.0]));
        let finals = |r: &Replay, i: usize| r.record(i)[layout.final_landmarks()].to_vec();
        for i in [0, 2, 3] {
            assert_eq!(finals(&replay, i), vec![2.0, 0.0, -2.0], "record {i}");
        }
        assert_eq!(
            finals(&replay, 1),
            pending.to_vec(),
            "source 1's episode has not ended"
        );
        // source 1's episode ends after the ring has overwritten its first record (capacity 8)
        for t in 4..9 {
            replay.push_from(2, &labelled(layout, t as f32, [1.0, 1.0, 1.0]));
        }
        assert_eq!(replay.record(1)[0], 1.0);
        for t in 9..12 {
            replay.push_from(0, &labelled(layout, t as f32, pending));
        }
        assert_eq!(replay.record(1)[0], 9.0, "overwritten");
        replay.push_from(1, &labelled(layout, 12.0, [0.0, 1.0, 2.0]));
        assert_eq!(
            finals(&replay, 1),
            pending.to_vec(),
            "not source 1's record any more"
        );
        assert_eq!(
            finals(&replay, 4),
            vec![0.0, 1.0, 2.0],
            "its own last record"
        );
    }

    #[test]
    fn a_saved_buffer_loads_back_for_its_own_checkpoint_only() {
        let layout = TransitionLayout::new(&EnvConfig::default());
        let mut replay = Replay::new(layout, 3);
        for v in 0..5 {
            replay.push(&vec![v as f32; layout.len()]);
        }
        let dir = std::env::temp_dir().join(format!("intentions-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("replay.bin");
        assert_eq!(Replay::saved_episodes(&path).unwrap(), None);
        replay.save(&path, 40).unwrap();
        assert_eq!(Replay::saved_episodes(&path).unwrap(), Some(40));
        let back = Replay::load(&path, layout, 40).unwrap();
        assert_eq!((back.len, back.next, &back.data), (3, 2, &replay.data));
        let stale = Replay::load(&path, layout, 80).unwrap_err().to_string();
        assert!(
            stale.contains("replay.bin") && stale.contains("40"),
            "{stale}"
        );
        std::fs::write(&path, b"something else").unwrap();
        assert!(Replay::saved_episodes(&path).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
