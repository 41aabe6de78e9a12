//! Faults injected on purpose, for the fault-matrix tests (`tests/tests/faults.rs`,
//! docs/reliability.md). Read once per process from hidden environment variables; unset in every
//! normal run, where none of this does anything.
//!
//! * `INTENTIONS_FAULT_CHECKPOINT_PAUSE_MS=N`: every checkpoint write pauses N ms after its temporary
//!   file is written and synced and before the rename, so that a test can kill a process while a
//!   checkpoint is being written (the temporary `.ckpt-….bin.tmp-PID` file is visible meanwhile),
//!   or keep a short run going past the heartbeat timeout whatever the CPU's speed.
//! * `INTENTIONS_FAULT_CHECKPOINT_ENOSPC_AFTER=N`: the first N checkpoint writes of the process
//!   succeed; every later one fails as on a full disk (half the temporary file written, then
//!   `ENOSPC`).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// The faults of checkpoint writes in this process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CheckpointFaults {
    /// Pause between the synced temporary file and the rename.
    pub pause_before_rename: Option<Duration>,
    /// Writes that succeed before the disk is "full".
    pub enospc_after: Option<u64>,
}

/// Pause environment variable (milliseconds).
pub const PAUSE_VAR: &str = "INTENTIONS_FAULT_CHECKPOINT_PAUSE_MS";
/// Full-disk environment variable (successful writes before the failures).
pub const ENOSPC_VAR: &str = "INTENTIONS_FAULT_CHECKPOINT_ENOSPC_AFTER";

impl CheckpointFaults {
    fn from_env() -> Self {
        let number = |var: &str| {
            std::env::var(var)
                .ok()
                .and_then(|v| v.trim().parse::<u64>().ok())
        };
        Self {
            pause_before_rename: number(PAUSE_VAR).map(Duration::from_millis),
            enospc_after: number(ENOSPC_VAR),
        }
    }

    /// This process's faults (none unless the variables are set).
    pub fn get() -> Self {
        static FAULTS: OnceLock<CheckpointFaults> = OnceLock::new();
        *FAULTS.get_or_init(Self::from_env)
    }

    /// Counts one checkpoint write; whether it is to fail as on a full disk.
    pub fn disk_full_now(&self) -> bool {
        static WRITES: AtomicU64 = AtomicU64::new(0);
        let Some(after) = self.enospc_after else {
            return false;
        };
        WRITES.fetch_add(1, Ordering::Relaxed) >= after
    }
}
