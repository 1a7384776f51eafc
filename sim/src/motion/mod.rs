//! Trajectories, IMU and encoder synthesis, motor dynamics.
