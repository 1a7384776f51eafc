//! Readers of real point-cloud maps.
