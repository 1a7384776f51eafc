//! Hybrid MPC, the learned cost map, baseline policies.
