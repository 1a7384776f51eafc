//! Which cost map a configuration asks for, and loading it: a configured file, the
//! weights shipped in the repository's `models/`, or a seeded untrained network.

use std::path::{Path, PathBuf};

use crate::compact::CompactCostMap;
use crate::compact_file::COMPACT_MAGIC;
use crate::config::{ControllerConfig, Inference};
use crate::mlp::NeuralCostMap;
use crate::weights::WeightsError;

/// The shipped f32 reference, in `models/`.
pub const SHIPPED_F32: &str = "aeos-cost-map.ncm";
/// The shipped compact int8 form, in `models/`.
pub const SHIPPED_COMPACT: &str = "aeos-cost-map.nc8";

/// A loaded cost map: the f32 reference (the compact form is quantised from it), or the
/// compact form alone.
#[derive(Debug, Clone)]
pub enum CostMapWeights {
    F32(NeuralCostMap),
    Compact(CompactCostMap),
}

/// Weights, where they came from, and the provenance their file records.
#[derive(Debug, Clone)]
pub struct LoadedWeights {
    pub weights: CostMapWeights,
    pub path: PathBuf,
    pub provenance: String,
}

/// Where the shipped weights are looked for, in order: `models/` in the working directory,
/// beside the executable, two levels above it (a cargo `target/<profile>/`), and
/// `../share/aeos/models` from it (an installed tree).
pub fn shipped_candidates(file: &str) -> Vec<PathBuf> {
    let mut out = vec![Path::new("models").join(file)];
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(Path::to_owned))
    {
        out.push(dir.join("models").join(file));
        if let Some(root) = dir.parent().and_then(Path::parent) {
            out.push(root.join("models").join(file));
        }
        if let Some(prefix) = dir.parent() {
            out.push(prefix.join("share/aeos/models").join(file));
        }
    }
    out
}

/// The shipped weights' file for `inference`.
pub fn shipped_path(inference: Inference) -> Result<PathBuf, WeightsError> {
    let file = match inference {
        Inference::Compact => SHIPPED_COMPACT,
        Inference::F32 => SHIPPED_F32,
    };
    let searched = shipped_candidates(file);
    searched
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or(WeightsError::NotShipped { searched })
}

/// Whether `path` starts with the compact file's magic.
fn is_compact(path: &Path) -> Result<bool, WeightsError> {
    let mut magic = [0u8; 8];
    let mut file = std::fs::File::open(path).map_err(|source| WeightsError::Io {
        path: path.to_owned(),
        source,
    })?;
    Ok(std::io::Read::read_exact(&mut file, &mut magic).is_ok() && magic == COMPACT_MAGIC)
}

impl LoadedWeights {
    /// The weights `config` asks for (`weights`, else the shipped ones); `None` when it
    /// asks for an untrained network.
    pub fn for_config(config: &ControllerConfig) -> Result<Option<Self>, WeightsError> {
        if config.untrained {
            return Ok(None);
        }
        let path = match &config.weights {
            Some(path) => path.clone(),
            None => shipped_path(config.inference)?,
        };
        Self::load(&path, config.inference).map(Some)
    }

    pub fn load(path: &Path, inference: Inference) -> Result<Self, WeightsError> {
        let (weights, provenance) = if is_compact(path)? {
            if inference == Inference::F32 {
                return Err(WeightsError::NeedsReference {
                    path: path.to_owned(),
                });
            }
            let (compact, provenance) = CompactCostMap::load_with_provenance(path)?;
            (CostMapWeights::Compact(compact), provenance)
        } else {
            let (network, provenance) = NeuralCostMap::load_with_provenance(path)?;
            (CostMapWeights::F32(network), provenance)
        };
        Ok(Self {
            weights,
            path: path.to_owned(),
            provenance,
        })
    }
}
