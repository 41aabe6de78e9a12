//! Files that are either wholly written or not at all.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{CommonError, io_error};
use crate::fault::CheckpointFaults;

/// The temporary file an atomic write of `path` goes through: `.NAME.tmp-PID` in the same folder, so
/// the final rename stays on one file system.
pub fn temp_beside(path: &Path) -> PathBuf {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` to `path` through a temporary file in the same folder, synced, then renamed over the
/// target: a crash or a full disk leaves either the old file or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CommonError> {
    write_atomic_with(path, bytes, CheckpointFaults::default())
}

/// [`write_atomic`] with the injected `faults` of a checkpoint write (`crate::fault`).
pub fn write_atomic_with(
    path: &Path,
    bytes: &[u8],
    faults: CheckpointFaults,
) -> Result<(), CommonError> {
    let tmp = temp_beside(path);
    let result = (|| {
        let mut file = File::create(&tmp)?;
        if faults.disk_full_now() {
            file.write_all(&bytes[..bytes.len() / 2])?;
            return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
        }
        file.write_all(bytes)?;
        file.sync_all()?;
        if let Some(pause) = faults.pause_before_rename {
            std::thread::sleep(pause);
        }
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_error(path, e));
    }
    Ok(())
}

/// Pins the calling thread (the whole process, when called from `main` before other threads start)
/// to CPU `core`.
pub fn pin_to_core(core: usize) -> Result<(), CommonError> {
    if core >= online_cores() {
        return Err(CommonError::InvalidConfig(format!(
            "--core {core}: no such CPU core on this machine"
        )));
    }
    if core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
        Ok(())
    } else {
        Err(CommonError::InvalidConfig(format!(
            "--core {core}: the operating system refused the pinning"
        )))
    }
}

/// Puts the calling thread (and the threads it starts later: call it first) in Linux's idle scheduling class (`SCHED_IDLE`): it runs only when its
/// cores have nothing else to run, so a helper process that shares a core with the learner takes none
/// of the learner's time.
#[allow(unsafe_code)]
pub fn set_idle_priority() -> Result<(), CommonError> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `sched_setscheduler` reads the `sched_param` we pass by reference for the duration of the
    // call only; pid 0 is the calling process.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(CommonError::InvalidConfig(format!(
            "cannot lower the evaluator to idle priority: {}",
            std::io::Error::last_os_error()
        )))
    }
}

/// CPU time (user + system) this process has used so far, in seconds (0 if the kernel does not say).
#[allow(unsafe_code)]
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: an all-zero `rusage` is a valid value of this plain C struct.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `getrusage` writes one `rusage` into the struct we pass and keeps no reference to it.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    if rc != 0 {
        return 0.0;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

/// CPU cores of the machine (not only those this process may run on).
pub fn online_cores() -> usize {
    std::fs::read_to_string("/proc/cpuinfo")
        .map(|t| t.lines().filter(|l| l.starts_with("processor")).count())
        .ok()
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}
