//! `intentions._intentions`: the Rust core of the Python package `intentions` (docs/python.md).
//!
//! Two classes over the library crates: [`vec_env::VecEnv`], many paper-era simple_spread worlds
//! stepped in one call with the GIL released (`mpe::vec_env`), and [`agents::Agents`], the acting
//! networks of a checkpoint with their hidden layers and the evaluation of `intentions evaluate`
//! (`evaluator::evaluate`). The pure-Python layer (`python/intentions/`) adds PettingZoo's and
//! Gymnasium's interfaces and the metric loaders.

use pyo3::prelude::*;

mod agents;
mod errors;
mod vec_env;

/// The module `intentions._intentions`.
#[pymodule]
fn _intentions(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<vec_env::VecEnv>()?;
    m.add_class::<agents::Agents>()?;
    m.add_class::<agents::Seatings>()?;
    m.add("ACTION_DIM", mpe::ACTION_DIM)?;
    m.add("EPISODE_LEN", mpe::EPISODE_LEN)?;
    Ok(())
}
