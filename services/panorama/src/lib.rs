//! Sliding local map -> panoramic depth maps (high-res with normals, and 80x40).
