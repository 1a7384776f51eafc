//! Ray casting against scene geometry.
