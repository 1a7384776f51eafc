//! Pictures people would rather look at than read: scenes from above, scans coloured by time.

pub mod canvas;
pub mod scene_views;
