//! The environment: MPE's simple_spread as the paper ran it (reference §1), the scripted Sheldon
//! partner that always heads for one landmark, replayable scenarios of fixed initial states and
//! actions, and a vector of worlds stepped together (the Python package's `VecEnv`).
//!
//! Depends only on the project's random streams (`rng`): no networks, no transport, no files but a
//! scenario's.

pub mod scenario;
pub mod sheldon_partner;
mod simple_spread;
pub mod vec_env;

pub use simple_spread::*;
