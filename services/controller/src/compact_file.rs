//! The compact cost map's file, little-endian: the int8 form that the controller runs,
//! stored as quantised so that what ships is what flies.
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `AEOSNC8\0` |
//! | 8 | 4 | format version, u32 = 1 |
//! | 12 | 4 | feature layout version, u32 = [`FEATURE_LAYOUT_VERSION`] |
//! | 16 | 12 | output mapping: q_min f32, q_max f32, lin_scale f32 |
//! | 28 | 4 | reserved, u32 = 0 |
//! | 32 | ... | layer 1 depth columns i8 `[256][3200]`, their row scales f32 `[256]`, the state columns f32 `[256][7]`, bias f32 `[256]` |
//! | ... | ... | layer 2 i8 `[256][256]`, row scales f32 `[256]`, bias f32 `[256]` |
//! | ... | ... | layer 3 f32 `[4][256]`, bias f32 `[4]` |
//! | ... | 4 + n | provenance: length n u32 (at most 64 KiB), then n bytes of UTF-8 (JSON) |
//!
//! Every float must be finite, every scale positive, and no int8 value -128 (the
//! quantiser's range is symmetric).

use std::path::Path;

use aeos_isa::Isa;

use crate::compact::{CompactCostMap, QuantisedRows};
use crate::cost_nn::OutputMapping;
use crate::features::{DEPTH_INPUTS, FEATURE_LAYOUT_VERSION, STATE_INPUTS};
use crate::int8_dot::DotKernel;
use crate::mlp::{HIDDEN, OUTPUTS};
use crate::weights::{
    push_provenance, read_bounded, read_provenance, write_by_rename, Reader, WeightsError,
    WeightsProblem, MAX_PROVENANCE_BYTES,
};

pub const COMPACT_MAGIC: [u8; 8] = *b"AEOSNC8\0";
pub const COMPACT_FORMAT_VERSION: u32 = 1;
const HEADER_BYTES: usize = 32;

/// File length without provenance.
pub fn compact_file_len() -> usize {
    let int8 = HIDDEN * DEPTH_INPUTS + HIDDEN * HIDDEN;
    let f32s =
        HIDDEN + HIDDEN * STATE_INPUTS + HIDDEN + HIDDEN + HIDDEN + OUTPUTS * HIDDEN + OUTPUTS;
    HEADER_BYTES + int8 + 4 * f32s + 4
}

impl CompactCostMap {
    pub fn load(path: impl AsRef<Path>) -> Result<Self, WeightsError> {
        Ok(Self::load_with_provenance(path)?.0)
    }

    pub fn load_with_provenance(path: impl AsRef<Path>) -> Result<(Self, String), WeightsError> {
        let path = path.as_ref();
        let bytes = read_bounded(path, compact_file_len() + MAX_PROVENANCE_BYTES)?;
        let loaded = Self::from_file_bytes(&bytes).map_err(|problem| WeightsError::Invalid {
            path: path.to_owned(),
            problem,
        })?;
        tracing::info!(path = %path.display(), "loaded compact cost-map weights");
        Ok(loaded)
    }

    pub fn save_with_provenance(
        &self,
        path: impl AsRef<Path>,
        provenance: &str,
    ) -> Result<(), WeightsError> {
        write_by_rename(path.as_ref(), &self.to_file_bytes(provenance))
    }

    pub fn to_file_bytes(&self, provenance: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(compact_file_len() + provenance.len());
        out.extend_from_slice(&COMPACT_MAGIC);
        out.extend_from_slice(&COMPACT_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&FEATURE_LAYOUT_VERSION.to_le_bytes());
        let m = self.mapping;
        for v in [m.q_min, m.q_max, m.lin_scale] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&0u32.to_le_bytes());
        let floats = |out: &mut Vec<u8>, values: &[f32]| {
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        };
        let int8s = |out: &mut Vec<u8>, values: &[i8]| out.extend(values.iter().map(|&v| v as u8));
        int8s(&mut out, &self.l1_depth.values);
        floats(&mut out, &self.l1_depth.scales);
        floats(&mut out, &self.l1_state);
        floats(&mut out, &self.b1);
        int8s(&mut out, &self.l2.values);
        floats(&mut out, &self.l2.scales);
        floats(&mut out, &self.b2);
        floats(&mut out, &self.l3);
        floats(&mut out, &self.b3);
        push_provenance(&mut out, provenance);
        out
    }

    pub fn from_file_bytes(bytes: &[u8]) -> Result<(Self, String), WeightsProblem> {
        if bytes.len() >= 8 && bytes[..8] != COMPACT_MAGIC {
            let mut found = [0u8; 8];
            found.copy_from_slice(&bytes[..8]);
            return Err(WeightsProblem::WrongMagic { found });
        }
        if bytes.len() < compact_file_len() {
            return Err(WeightsProblem::WrongLength {
                actual: bytes.len(),
                expected: compact_file_len(),
            });
        }
        let mut r = Reader { bytes, at: 8 };
        let version = r.u32();
        if version != COMPACT_FORMAT_VERSION {
            return Err(WeightsProblem::WrongVersion {
                found: version,
                expected: COMPACT_FORMAT_VERSION,
            });
        }
        let layout = r.u32();
        if layout != FEATURE_LAYOUT_VERSION {
            return Err(WeightsProblem::WrongFeatureLayout { found: layout });
        }
        let provenance = read_provenance(bytes, compact_file_len() - 4)?;
        let mapping = OutputMapping {
            q_min: r.f32(),
            q_max: r.f32(),
            lin_scale: r.f32(),
        };
        if let Some(problem) = mapping.problem() {
            return Err(WeightsProblem::BadMapping(problem));
        }
        r.at = HEADER_BYTES;
        let l1_depth = rows(&mut r, DEPTH_INPUTS, 0)?;
        let l1_state = r.finite_f32s(HIDDEN * STATE_INPUTS, 0, "state weights")?;
        let b1 = r.finite_f32s(HIDDEN, 0, "bias")?;
        let l2 = rows(&mut r, HIDDEN, 1)?;
        let b2 = r.finite_f32s(HIDDEN, 1, "bias")?;
        let l3 = r.finite_f32s(OUTPUTS * HIDDEN, 2, "weights")?;
        let b3 = r.finite_f32s(OUTPUTS, 2, "bias")?;
        let compact = Self {
            l1_depth,
            l1_state,
            b1,
            l2,
            b2,
            l3,
            b3,
            mapping,
            kernel: DotKernel::for_isa(Isa::detect(), &[DEPTH_INPUTS, HIDDEN]),
        };
        Ok((compact, provenance))
    }
}

/// `HIDDEN` int8 rows of `columns`, then their scales.
fn rows(r: &mut Reader<'_>, columns: usize, layer: usize) -> Result<QuantisedRows, WeightsProblem> {
    let count = HIDDEN * columns;
    let raw = &r.bytes[r.at..r.at + count];
    if let Some(index) = raw.iter().position(|&b| b as i8 == i8::MIN) {
        return Err(WeightsProblem::BadCompact(format!(
            "layer {layer} int8 weights[{index}] = -128, outside the quantiser's range"
        )));
    }
    let values = raw.iter().map(|&b| b as i8).collect();
    r.at += count;
    let scales = r.finite_f32s(HIDDEN, layer, "scales")?;
    if let Some(index) = scales.iter().position(|&s| s <= 0.0) {
        return Err(WeightsProblem::BadCompact(format!(
            "layer {layer} scales[{index}] = {} is not positive",
            scales[index]
        )));
    }
    Ok(QuantisedRows {
        columns,
        values,
        scales,
    })
}
