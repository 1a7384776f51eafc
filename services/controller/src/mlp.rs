//! The learned cost map: an MLP from the encoded panorama and state ([`NetworkInput`]) to
//! the four coefficients of C_nn ([`LearnedCost`]): 3207 -> 256 ReLU -> 256 ReLU -> 4, then
//! the [`OutputMapping`]. This is the f32 reference; [`CompactCostMap`] is the fast path.

use crate::compact::CompactCostMap;
use crate::cost_nn::{LearnedCost, OutputMapping};
use crate::features::{NetworkInput, DEPTH_INPUTS, NETWORK_INPUTS};
use crate::rng::SplitMix64;

pub const HIDDEN: usize = 256;
pub const OUTPUTS: usize = 4;
/// (inputs, outputs) of each dense layer.
pub const LAYER_SHAPES: [(usize, usize); 3] = [
    (NETWORK_INPUTS, HIDDEN),
    (HIDDEN, HIDDEN),
    (HIDDEN, OUTPUTS),
];

/// A dense layer, `weights` row-major `[outputs][inputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseLayer {
    pub inputs: usize,
    pub outputs: usize,
    pub weights: Vec<f32>,
    pub bias: Vec<f32>,
}

impl DenseLayer {
    pub fn row(&self, output: usize) -> &[f32] {
        &self.weights[output * self.inputs..(output + 1) * self.inputs]
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct NeuralCostMap {
    /// Exactly three layers of [`LAYER_SHAPES`].
    pub(crate) layers: [DenseLayer; 3],
    pub(crate) mapping: OutputMapping,
}

impl NeuralCostMap {
    /// Deterministic initialisation: He normal (std sqrt(2 / fan_in)) for the two ReLU
    /// layers, LeCun normal (std sqrt(1 / fan_in)) for the linear head, zero biases.
    pub fn seeded(seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let mut layer = |index: usize| {
            let (inputs, outputs) = LAYER_SHAPES[index];
            let gain = if index < 2 { 2.0 } else { 1.0 };
            let std = (gain / inputs as f64).sqrt();
            DenseLayer {
                inputs,
                outputs,
                weights: (0..inputs * outputs)
                    .map(|_| (std * rng.normal()) as f32)
                    .collect(),
                bias: vec![0.0; outputs],
            }
        };
        let layers = [layer(0), layer(1), layer(2)];
        Self {
            layers,
            mapping: OutputMapping::default(),
        }
    }

    pub fn layers(&self) -> &[DenseLayer; 3] {
        &self.layers
    }

    pub fn layers_mut(&mut self) -> &mut [DenseLayer; 3] {
        &mut self.layers
    }

    pub fn mapping(&self) -> OutputMapping {
        self.mapping
    }

    pub fn set_mapping(&mut self, mapping: OutputMapping) {
        self.mapping = mapping;
    }

    /// The int8 network built from these weights.
    pub fn compact(&self) -> CompactCostMap {
        CompactCostMap::from_network(self)
    }

    /// The raw outputs (before the mapping).
    pub fn infer_raw(&self, input: &NetworkInput) -> [f32; OUTPUTS] {
        let [l1, l2, l3] = &self.layers;
        let mut h1 = [0.0f32; HIDDEN];
        for (j, h) in h1.iter_mut().enumerate() {
            let row = l1.row(j);
            let pre = dot(&row[..DEPTH_INPUTS], &input.depth)
                + dot(&row[DEPTH_INPUTS..], &input.state)
                + l1.bias[j];
            *h = pre.max(0.0);
        }
        let mut h2 = [0.0f32; HIDDEN];
        for (j, h) in h2.iter_mut().enumerate() {
            *h = (dot(l2.row(j), &h1) + l2.bias[j]).max(0.0);
        }
        let mut raw = [0.0f32; OUTPUTS];
        for (j, z) in raw.iter_mut().enumerate() {
            *z = dot(l3.row(j), &h2) + l3.bias[j];
        }
        raw
    }

    pub fn infer(&self, input: &NetworkInput) -> LearnedCost {
        self.mapping.apply(self.infer_raw(input))
    }
}

/// Dot product with eight independent partial sums, so that it vectorises.
#[inline]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut partial = [0.0f32; LANES];
    let (a_body, a_tail) = a.split_at(a.len() - a.len() % LANES);
    let (b_body, b_tail) = b.split_at(a_body.len());
    for (x, y) in a_body.chunks_exact(LANES).zip(b_body.chunks_exact(LANES)) {
        for l in 0..LANES {
            partial[l] += x[l] * y[l];
        }
    }
    let mut sum: f32 = partial.iter().sum();
    for (x, y) in a_tail.iter().zip(b_tail) {
        sum += x * y;
    }
    sum
}
