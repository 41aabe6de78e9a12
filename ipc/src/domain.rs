//! A run's iceoryx2 domain: its config prefix, the nodes of its processes, whether a process is
//! alive, and the files it leaves in `/dev/shm` and `/tmp/iceoryx2`.

use std::path::Path;
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use super::{IpcContext, IpcError};

/// The iceoryx2 node type of every process.
pub type IpcNode = Node<ipc::Service>;

/// The file-name prefix of a run's iceoryx2 domain.
pub fn domain_prefix(run_id: &str) -> String {
    format!("intentions_{run_id}_")
}

/// The iceoryx2 config of a run: defaults (no config-file lookup, no warning) with the run's prefix.
pub fn run_config(run_id: &str) -> Result<Config, IpcError> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(domain_prefix(run_id).as_bytes()).ipc("run id as a file prefix")?;
    Ok(config)
}

/// The node of process `name` in run `run_id`. Installs iceoryx2's SIGINT/SIGTERM handler at once
/// (iceoryx2 installs it lazily on the first wait), so `node.wait` reports a termination request.
pub fn node(run_id: &str, name: &str) -> Result<IpcNode, IpcError> {
    let node = build_node(run_id, name, SignalHandlingMode::HandleTerminationRequests)?;
    let _ = node.wait(Duration::ZERO);
    Ok(node)
}

/// A node that leaves the signals alone (launch tells SIGINT from SIGTERM itself).
pub fn node_without_signal_handling(run_id: &str, name: &str) -> Result<IpcNode, IpcError> {
    build_node(run_id, name, SignalHandlingMode::Disabled)
}

fn build_node(run_id: &str, name: &str, signals: SignalHandlingMode) -> Result<IpcNode, IpcError> {
    set_log_level_from_env_or(LogLevel::Error);
    let config = run_config(run_id)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).ipc("node name")?)
        .config(&config)
        .signal_handling_mode(signals)
        .create::<ipc::Service>()
        .ipc("create node")
}

/// Whether a live node named `name` exists in the run's domain (dead ones are cleaned up on the way).
pub fn node_alive(run_id: &str, name: &str) -> bool {
    let Ok(config) = run_config(run_id) else {
        return false;
    };
    let mut alive = false;
    let _ = IpcNode::list(&config, |state| {
        match state {
            NodeState::Alive(view)
                if view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str() == name) =>
            {
                alive = true;
            }
            NodeState::Dead(view) => {
                let _ = view.try_remove_stale_resources();
            }
            _ => {}
        }
        CallbackProgression::Continue
    });
    alive
}

/// Where iceoryx2 0.10 puts the files of a domain (default config).
const DOMAIN_DIRS: [&str; 4] = [
    "/dev/shm",
    "/tmp/iceoryx2",
    "/tmp/iceoryx2/nodes",
    "/tmp/iceoryx2/services",
];

/// Removes every file of the run's domain from `/dev/shm` and `/tmp/iceoryx2` (sockets included).
/// Only for a domain no live process uses: launch calls it after all children have exited.
pub fn remove_run_files(run_id: &str) -> usize {
    let prefix = domain_prefix(run_id);
    let mut removed = 0;
    for dir in DOMAIN_DIRS {
        removed += remove_prefixed(Path::new(dir), &prefix);
    }
    removed
}

fn remove_prefixed(dir: &Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !name.starts_with(prefix) {
            continue;
        }
        let path = entry.path();
        let ok = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        if ok.is_ok() {
            removed += 1;
        }
    }
    removed
}

/// The files of a run's domain still present (for tests and diagnostics).
pub fn run_files(run_id: &str) -> Vec<String> {
    let prefix = domain_prefix(run_id);
    let mut found = Vec::new();
    for dir in DOMAIN_DIRS {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                if name.starts_with(&prefix) {
                    found.push(format!("{dir}/{name}"));
                }
            }
        }
    }
    found
}

/// Live nodes of the run's domain (dead ones are cleaned up on the way).
pub fn live_nodes(run_id: &str) -> usize {
    let Ok(config) = run_config(run_id) else {
        return 0;
    };
    let mut alive = 0;
    let _ = IpcNode::list(&config, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(view) => {
                let _ = view.try_remove_stale_resources();
            }
            _ => {}
        }
        CallbackProgression::Continue
    });
    alive
}

/// What launch does after its children have exited, done by the last process of a run whose
/// launch was killed: removes the run's files once no live node is left in its domain (the caller's
/// own node already dropped). Returns the files removed.
pub fn remove_run_files_if_unused(run_id: &str) -> usize {
    if live_nodes(run_id) == 0 {
        remove_run_files(run_id)
    } else {
        0
    }
}

/// [`remove_run_files_if_unused`] for the run of `run_dir` (nothing when its config.toml is gone).
pub fn remove_run_files_if_last(run_dir: &Path) -> usize {
    common::config::ConfigFile::load(&common::run_dir::RunDir::new(run_dir).config())
        .map_or(0, |f| remove_run_files_if_unused(&f.deploy.run_id))
}
