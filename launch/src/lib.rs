//! `launch`: the `pour` command. Parses the operator's request, starts and
//! supervises the processes of a pour cell (pour-sim, perception,
//! rt-control), sends the request, shows progress, and reports the result.
//!
//! Nothing depends on this crate. It reads the simulator's data files (drink
//! and container names, densities, volume curves) through `sim`, and meets
//! the other processes only through shared memory.

pub mod bench;
pub mod report;
pub mod sim_pour;
pub mod supervisor;
