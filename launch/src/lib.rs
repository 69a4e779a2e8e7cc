//! `launch`: the `pour` command. Parses the operator's request (flags, or
//! words: `words`, optionally read by an LLM: `llm`), starts and
//! supervises the processes of a pour cell (pour-sim, perception,
//! rt-control), sends the request, shows progress, and reports the result.
//!
//! Nothing depends on this crate, and it depends on nothing but
//! `shared-types`: it meets the other processes only through shared memory,
//! and what the simulator's data files offer it asks pour-sim, which owns
//! them (`pour-sim --check`, `--list`). Its decisions read rt-control's
//! status and perception's estimates, never the simulator's truth; the
//! scale service (a sim-only referee) feeds the report alone.

pub mod bench;
pub mod bench_ipc;
pub mod bench_rt;
pub mod calibrate;
pub mod calibrate_glass;
pub mod calibration;
pub mod experiments;
pub mod glass;
pub mod llm;
pub mod plot;
pub mod report;
pub mod run_folder;
pub mod sim_pour;
pub mod supervisor;
pub mod words;
pub mod words_pour;
