//! The stage cores chained in one process, without a bus: what `aeos lio`, `aeos fly
//! --lockstep` and the benchmarks run; [`ClosedLoop`] is the whole loop with the simulator. Each stage writes the same wire messages its
//! process publishes, so a lockstep run and a process run can be compared byte for byte.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod active_chain;
pub mod closed_loop;
pub mod odometry_chain;

pub use active_chain::{ActiveChain, ActiveChainConfig, ActiveError, ActiveOutput};
pub use closed_loop::{
    ClosedLoop, ClosedLoopConfig, ClosedLoopError, NoRecorder, Produced, Recorder, ScanReport,
    Start, StepOutput,
};
pub use odometry_chain::{ChainError, OdometryChain, OdometryOutput};
