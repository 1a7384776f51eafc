//! The weights file of the learned cost map (the f32 reference), little-endian:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `AEOSNCM\0` |
//! | 8 | 4 | format version, u32 = 2 |
//! | 12 | 4 | layer count, u32 = 3 |
//! | 16 | 24 | per layer: inputs u32, outputs u32 (3207 x 256, 256 x 256, 256 x 4) |
//! | 40 | 12 | output mapping: q_min f32, q_max f32, lin_scale f32 |
//! | 52 | 4 | feature layout version, u32 = [`FEATURE_LAYOUT_VERSION`] |
//! | 56 | ... | per layer: weights f32 `[outputs][inputs]` row-major, then bias f32 `[outputs]` |
//! | ... | 4 + n | provenance: length n u32 (at most 64 KiB), then n bytes of UTF-8 (JSON) |
//!
//! The file is exactly that long. `load` checks every field and that every number is
//! finite; `save` writes a sibling temporary file and renames it over the target, so a
//! failed save never leaves a half-written weights file. The compact int8 form has its
//! own file ([`crate::compact_file`]).

use crate::cost_nn::OutputMapping;
use crate::features::FEATURE_LAYOUT_VERSION;
use crate::mlp::{DenseLayer, NeuralCostMap, LAYER_SHAPES};
use std::path::{Path, PathBuf};

pub const MAGIC: [u8; 8] = *b"AEOSNCM\0";
pub const FORMAT_VERSION: u32 = 2;
const HEADER_BYTES: usize = 56;
/// The provenance text's largest length.
pub const MAX_PROVENANCE_BYTES: usize = 64 * 1024;

/// What is wrong with a weights file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WeightsProblem {
    #[error("truncated or padded: {actual} bytes, expected {expected}")]
    WrongLength { actual: usize, expected: usize },
    #[error("not a cost-map weights file (magic {found:?}, expected {MAGIC:?})")]
    WrongMagic { found: [u8; 8] },
    #[error("format version {found}, this build reads version {expected}")]
    WrongVersion { found: u32, expected: u32 },
    #[error(
        "feature layout version {found}, this build encodes its inputs as version {FEATURE_LAYOUT_VERSION}: \
         the network was trained on other inputs"
    )]
    WrongFeatureLayout { found: u32 },
    #[error("provenance: {0}")]
    BadProvenance(String),
    #[error("{0}")]
    BadCompact(String),
    #[error("{found} layers, expected 3")]
    WrongLayerCount { found: u32 },
    #[error(
        "layer {layer} is {inputs} -> {outputs}, expected {expected_inputs} -> {expected_outputs}"
    )]
    WrongShape {
        layer: usize,
        inputs: u32,
        outputs: u32,
        expected_inputs: usize,
        expected_outputs: usize,
    },
    #[error("{0}")]
    BadMapping(String),
    #[error("layer {layer} {part}[{index}] = {value} is not finite")]
    NonFinite {
        layer: usize,
        part: &'static str,
        index: usize,
        value: f32,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    #[error("weights file {}: {problem}", path.display())]
    Invalid {
        path: PathBuf,
        problem: WeightsProblem,
    },
    #[error("weights file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "no shipped cost-map weights (looked for {}); set [controller] weights, or untrained = true for a seeded network",
        searched.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    NotShipped { searched: Vec<PathBuf> },
    #[error(
        "weights file {}: the compact int8 form, but inference = \"f32\" needs the f32 reference (.ncm)",
        path.display()
    )]
    NeedsReference { path: PathBuf },
}

/// File length for the fixed layer shapes and `provenance_bytes` of provenance.
pub fn file_len_with(provenance_bytes: usize) -> usize {
    HEADER_BYTES
        + LAYER_SHAPES
            .iter()
            .map(|&(inputs, outputs)| 4 * outputs * (inputs + 1))
            .sum::<usize>()
        + 4
        + provenance_bytes
}

/// File length without provenance.
pub fn file_len() -> usize {
    file_len_with(0)
}

/// Reads at most `limit + 1` bytes: a wrong file (or /dev/zero) is named without being
/// read whole.
pub(crate) fn read_bounded(path: &Path, limit: usize) -> Result<Vec<u8>, WeightsError> {
    let io = |source| WeightsError::Io {
        path: path.to_owned(),
        source,
    };
    let mut bytes = Vec::with_capacity(limit.min(1 << 24) + 1);
    std::io::Read::read_to_end(
        &mut std::io::Read::take(std::fs::File::open(path).map_err(io)?, limit as u64 + 1),
        &mut bytes,
    )
    .map_err(io)?;
    Ok(bytes)
}

/// Writes `bytes` to a sibling temporary file and renames it over `path`.
pub(crate) fn write_by_rename(path: &Path, bytes: &[u8]) -> Result<(), WeightsError> {
    let io = |source| WeightsError::Io {
        path: path.to_owned(),
        source,
    };
    let mut temporary = path.as_os_str().to_owned();
    temporary.push(".partial");
    let temporary = PathBuf::from(temporary);
    std::fs::write(&temporary, bytes).map_err(io)?;
    std::fs::rename(&temporary, path).map_err(io)
}

/// Appends the provenance trailer.
pub(crate) fn push_provenance(out: &mut Vec<u8>, provenance: &str) {
    let text = &provenance.as_bytes()[..provenance.len().min(MAX_PROVENANCE_BYTES)];
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(text);
}

/// The provenance trailer that starts at `at`, which must end the file.
pub(crate) fn read_provenance(bytes: &[u8], at: usize) -> Result<String, WeightsProblem> {
    let Some(length) = bytes.get(at..at + 4) else {
        return Err(WeightsProblem::WrongLength {
            actual: bytes.len(),
            expected: at + 4,
        });
    };
    let length = u32::from_le_bytes([length[0], length[1], length[2], length[3]]) as usize;
    if length > MAX_PROVENANCE_BYTES {
        return Err(WeightsProblem::BadProvenance(format!(
            "{length} bytes, at most {MAX_PROVENANCE_BYTES}"
        )));
    }
    let expected = at + 4 + length;
    if bytes.len() != expected {
        return Err(WeightsProblem::WrongLength {
            actual: bytes.len(),
            expected,
        });
    }
    String::from_utf8(bytes[at + 4..].to_vec())
        .map_err(|e| WeightsProblem::BadProvenance(format!("not UTF-8: {e}")))
}

impl NeuralCostMap {
    pub fn load(path: impl AsRef<Path>) -> Result<Self, WeightsError> {
        Ok(Self::load_with_provenance(path)?.0)
    }

    /// The network and the provenance text its file records.
    pub fn load_with_provenance(path: impl AsRef<Path>) -> Result<(Self, String), WeightsError> {
        let path = path.as_ref();
        let bytes = read_bounded(path, file_len_with(MAX_PROVENANCE_BYTES))?;
        let loaded =
            Self::from_bytes_with_provenance(&bytes).map_err(|problem| WeightsError::Invalid {
                path: path.to_owned(),
                problem,
            })?;
        tracing::info!(path = %path.display(), "loaded cost-map weights");
        Ok(loaded)
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), WeightsError> {
        self.save_with_provenance(path, "")
    }

    pub fn save_with_provenance(
        &self,
        path: impl AsRef<Path>,
        provenance: &str,
    ) -> Result<(), WeightsError> {
        write_by_rename(path.as_ref(), &self.to_bytes_with_provenance(provenance))
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.to_bytes_with_provenance("")
    }

    pub fn to_bytes_with_provenance(&self, provenance: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(file_len_with(provenance.len()));
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&3u32.to_le_bytes());
        for layer in &self.layers {
            out.extend_from_slice(&(layer.inputs as u32).to_le_bytes());
            out.extend_from_slice(&(layer.outputs as u32).to_le_bytes());
        }
        for v in [
            self.mapping.q_min,
            self.mapping.q_max,
            self.mapping.lin_scale,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&FEATURE_LAYOUT_VERSION.to_le_bytes());
        for layer in &self.layers {
            for v in layer.weights.iter().chain(&layer.bias) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        push_provenance(&mut out, provenance);
        out
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WeightsProblem> {
        Ok(Self::from_bytes_with_provenance(bytes)?.0)
    }

    pub fn from_bytes_with_provenance(bytes: &[u8]) -> Result<(Self, String), WeightsProblem> {
        // The header is checked before the length, so that a foreign or older file is named
        // as such rather than as truncated.
        let mut reader = Reader { bytes, at: 0 };
        if bytes.len() >= 8 {
            let mut found = [0u8; 8];
            found.copy_from_slice(&bytes[..8]);
            if found != MAGIC {
                return Err(WeightsProblem::WrongMagic { found });
            }
        }
        if bytes.len() >= HEADER_BYTES {
            reader.at = 8;
            let version = reader.u32();
            if version != FORMAT_VERSION {
                return Err(WeightsProblem::WrongVersion {
                    found: version,
                    expected: FORMAT_VERSION,
                });
            }
            let count = reader.u32();
            if count != 3 {
                return Err(WeightsProblem::WrongLayerCount { found: count });
            }
            for (layer, &(expected_inputs, expected_outputs)) in LAYER_SHAPES.iter().enumerate() {
                let (inputs, outputs) = (reader.u32(), reader.u32());
                if (inputs as usize, outputs as usize) != (expected_inputs, expected_outputs) {
                    return Err(WeightsProblem::WrongShape {
                        layer,
                        inputs,
                        outputs,
                        expected_inputs,
                        expected_outputs,
                    });
                }
            }
            reader.at = 52;
            let layout = reader.u32();
            if layout != FEATURE_LAYOUT_VERSION {
                return Err(WeightsProblem::WrongFeatureLayout { found: layout });
            }
        }
        let fixed = file_len() - 4;
        if bytes.len() < file_len() {
            return Err(WeightsProblem::WrongLength {
                actual: bytes.len(),
                expected: file_len(),
            });
        }
        let provenance = read_provenance(bytes, fixed)?;
        reader.at = 40;
        let mapping = OutputMapping {
            q_min: reader.f32(),
            q_max: reader.f32(),
            lin_scale: reader.f32(),
        };
        if let Some(problem) = mapping.problem() {
            return Err(WeightsProblem::BadMapping(problem));
        }
        reader.at = HEADER_BYTES;
        let mut read_layer = |layer: usize| -> Result<DenseLayer, WeightsProblem> {
            let (inputs, outputs) = LAYER_SHAPES[layer];
            let weights = reader.finite_f32s(inputs * outputs, layer, "weights")?;
            let bias = reader.finite_f32s(outputs, layer, "bias")?;
            Ok(DenseLayer {
                inputs,
                outputs,
                weights,
                bias,
            })
        };
        let layers = [read_layer(0)?, read_layer(1)?, read_layer(2)?];
        Ok((Self { layers, mapping }, provenance))
    }
}

/// Reads little-endian fields; the caller has checked the length.
pub(crate) struct Reader<'a> {
    pub bytes: &'a [u8],
    pub at: usize,
}

impl Reader<'_> {
    pub fn take4(&mut self) -> [u8; 4] {
        let mut word = [0u8; 4];
        word.copy_from_slice(&self.bytes[self.at..self.at + 4]);
        self.at += 4;
        word
    }

    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take4())
    }

    pub fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take4())
    }

    pub fn finite_f32s(
        &mut self,
        count: usize,
        layer: usize,
        part: &'static str,
    ) -> Result<Vec<f32>, WeightsProblem> {
        let mut values = Vec::with_capacity(count);
        for index in 0..count {
            let value = self.f32();
            if !value.is_finite() {
                return Err(WeightsProblem::NonFinite {
                    layer,
                    part,
                    index,
                    value,
                });
            }
            values.push(value);
        }
        Ok(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> PathBuf {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    fn refusal(path: &Path) -> String {
        let err = NeuralCostMap::load(path).unwrap_err().to_string();
        assert!(
            err.contains(&path.display().to_string()),
            "no file name: {err}"
        );
        err
    }

    #[test]
    fn save_load_round_trip_is_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cost_map.bin");
        let mut network = NeuralCostMap::seeded(11);
        network.layers_mut()[1].bias[3] = -0.25;
        network.save(&path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes.len(), file_len());
        let loaded = NeuralCostMap::load(&path).unwrap();
        for (a, b) in network.layers().iter().zip(loaded.layers()) {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.weights), bits(&b.weights));
            assert_eq!(bits(&a.bias), bits(&b.bias));
        }
        assert_eq!(loaded, network);
        assert_eq!(loaded.to_bytes(), bytes);
        assert!(!dir.path().join("cost_map.bin.partial").exists());

        let provenance = "{\"steps\": 500000}";
        network.save_with_provenance(&path, provenance).unwrap();
        let (again, read) = NeuralCostMap::load_with_provenance(&path).unwrap();
        assert_eq!((again, read.as_str()), (network, provenance));
    }

    #[test]
    fn bad_files_are_refused_with_the_problem_named() {
        let dir = tempfile::tempdir().unwrap();
        let good = NeuralCostMap::seeded(3).to_bytes();

        let truncated = write(&dir, "truncated.bin", &good[..good.len() - 10]);
        let err = refusal(&truncated);
        assert!(
            err.contains("truncated") && err.contains(&file_len().to_string()),
            "{err}"
        );

        let mut bytes = good.clone();
        bytes[..8].copy_from_slice(b"NOTMAGIC");
        let err = refusal(&write(&dir, "magic.bin", &bytes));
        assert!(err.contains("magic"), "{err}");

        let mut bytes = good.clone();
        bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
        let err = refusal(&write(&dir, "version.bin", &bytes));
        assert!(
            err.contains("format version 1, this build reads version 2"),
            "{err}"
        );

        let mut bytes = good.clone();
        bytes[52..56].copy_from_slice(&7u32.to_le_bytes());
        let err = refusal(&write(&dir, "layout.bin", &bytes));
        assert!(err.contains("feature layout version 7"), "{err}");

        let mut bytes = NeuralCostMap::seeded(3).to_bytes_with_provenance("{}");
        bytes.pop();
        let err = refusal(&write(&dir, "provenance.bin", &bytes));
        assert!(err.contains("truncated"), "{err}");

        let mut bytes = good.clone();
        // Layer 1 claims 128 outputs.
        bytes[20..24].copy_from_slice(&128u32.to_le_bytes());
        let err = refusal(&write(&dir, "shape.bin", &bytes));
        assert!(
            err.contains("layer 0 is 3207 -> 128, expected 3207 -> 256"),
            "{err}"
        );

        let mut bytes = good.clone();
        let at = HEADER_BYTES + 4 * 1234;
        bytes[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let err = refusal(&write(&dir, "nan.bin", &bytes));
        assert!(
            err.contains("layer 0 weights[1234] = NaN is not finite"),
            "{err}"
        );

        let mut bytes = good.clone();
        bytes[40..44].copy_from_slice(&(-1.0f32).to_le_bytes());
        let err = refusal(&write(&dir, "mapping.bin", &bytes));
        assert!(err.contains("q_min -1"), "{err}");

        let err = refusal(&dir.path().join("missing.bin"));
        assert!(err.contains("No such file"), "{err}");
    }
}
