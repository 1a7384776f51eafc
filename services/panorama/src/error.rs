//! Errors of the panorama stage.

/// Bad input to the panorama stage, naming the field at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PanoramaError {
    /// A component of `world_from_body` is NaN or infinite.
    #[error("world_from_body.{field} is not finite: {value:?}")]
    NonFinitePose {
        field: &'static str,
        value: [f64; 4],
    },
    /// `world_from_body.orientation` is not a unit quaternion (zero, or far from norm 1).
    #[error("world_from_body.orientation has norm {norm}, expected a unit quaternion")]
    DegenerateQuaternion { norm: f64 },
    /// A caller-provided buffer does not match the panorama grid.
    #[error("{buffer} holds {actual} pixels, the {width}x{height} grid needs {expected}")]
    BufferSize {
        buffer: &'static str,
        width: usize,
        height: usize,
        expected: usize,
        actual: usize,
    },
    /// A configuration field is out of its valid range.
    #[error("panorama config: {field} {reason}")]
    InvalidConfig { field: &'static str, reason: String },
}
