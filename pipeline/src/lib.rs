//! The stage cores chained in one process, without a bus: what `aeos lio`, `aeos fly
//! --lockstep` and the benchmarks run. Each stage writes the same wire messages its
//! process publishes, so a lockstep run and a process run can be compared byte for byte.

pub mod active_chain;
pub mod odometry_chain;
pub mod stages;

pub use active_chain::{ActiveChain, ActiveChainConfig, ActiveError, ActiveOutput};
pub use odometry_chain::{ChainError, OdometryChain, OdometryOutput};
