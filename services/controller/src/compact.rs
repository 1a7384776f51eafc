//! The compact learned cost map: int8 weights with one scale per output row, u8
//! activations, exact i32 accumulation ([`DotKernel`]). About 0.9 MB (the f32 network is
//! 3.6 MB), so it stays in a 2 MB L2 cache between control steps.
//!
//! - Layer 1, depth columns: `w ~ s_j q_ji`, `s_j = max_i |w_ji| / 127`; the depth features
//!   (in [0, 1] by construction) are quantised to `round(255 x) / 255`.
//! - Layer 1, the 7 state columns: f32, exact (their scale varies, and they are few).
//! - Layer 2: int8 per row; the ReLU outputs of layer 1 are quantised per call to u8 with
//!   the scale `max(h) / 255`.
//! - Layer 3 (256 x 4) and all biases: f32.

use aeos_isa::Isa;

use crate::cost_nn::{LearnedCost, OutputMapping};
use crate::features::{NetworkInput, DEPTH_INPUTS, STATE_INPUTS};
use crate::int8_dot::{DotKernel, ROW_BLOCK};
use crate::mlp::{dot, DenseLayer, NeuralCostMap, HIDDEN, OUTPUTS};

const _: () = assert!(HIDDEN.is_multiple_of(ROW_BLOCK));

/// int8 rows with per-row scales.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct QuantisedRows {
    pub columns: usize,
    pub values: Vec<i8>,
    pub scales: Vec<f32>,
}

impl QuantisedRows {
    /// Columns `first..first + columns` of `layer`.
    fn from_columns(layer: &DenseLayer, first: usize, columns: usize) -> Self {
        let mut values = Vec::with_capacity(layer.outputs * columns);
        let mut scales = Vec::with_capacity(layer.outputs);
        for j in 0..layer.outputs {
            let row = &layer.row(j)[first..first + columns];
            let max = row.iter().fold(0.0f32, |m, w| m.max(w.abs()));
            let scale = if max > 0.0 { max / 127.0 } else { 1.0 };
            values.extend(
                row.iter()
                    .map(|w| (w / scale).round().clamp(-127.0, 127.0) as i8),
            );
            scales.push(scale);
        }
        Self {
            columns,
            values,
            scales,
        }
    }

    fn block(&self, first_row: usize) -> &[i8] {
        &self.values[first_row * self.columns..(first_row + ROW_BLOCK) * self.columns]
    }

    fn bytes(&self) -> usize {
        self.values.len() + 4 * self.scales.len()
    }
}

#[derive(Debug, Clone)]
pub struct CompactCostMap {
    pub(crate) l1_depth: QuantisedRows,
    /// `[HIDDEN][STATE_INPUTS]` f32.
    pub(crate) l1_state: Vec<f32>,
    pub(crate) b1: Vec<f32>,
    pub(crate) l2: QuantisedRows,
    pub(crate) b2: Vec<f32>,
    pub(crate) l3: Vec<f32>,
    pub(crate) b3: Vec<f32>,
    pub(crate) mapping: OutputMapping,
    pub(crate) kernel: DotKernel,
}

impl PartialEq for CompactCostMap {
    /// The same numbers, whatever kernel runs them.
    fn eq(&self, other: &Self) -> bool {
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        self.l1_depth == other.l1_depth
            && self.l2 == other.l2
            && bits(&self.l1_state) == bits(&other.l1_state)
            && bits(&self.b1) == bits(&other.b1)
            && bits(&self.b2) == bits(&other.b2)
            && bits(&self.l3) == bits(&other.l3)
            && bits(&self.b3) == bits(&other.b3)
            && self.mapping == other.mapping
    }
}

impl CompactCostMap {
    pub fn from_network(network: &NeuralCostMap) -> Self {
        let [l1, l2, l3] = network.layers();
        let l1_state = (0..l1.outputs)
            .flat_map(|j| l1.row(j)[DEPTH_INPUTS..].iter().copied())
            .collect();
        Self {
            l1_depth: QuantisedRows::from_columns(l1, 0, DEPTH_INPUTS),
            l1_state,
            b1: l1.bias.clone(),
            l2: QuantisedRows::from_columns(l2, 0, HIDDEN),
            b2: l2.bias.clone(),
            l3: l3.weights.clone(),
            b3: l3.bias.clone(),
            mapping: network.mapping(),
            kernel: DotKernel::for_isa(Isa::detect(), &[DEPTH_INPUTS, HIDDEN]),
        }
    }

    pub fn kernel(&self) -> DotKernel {
        self.kernel
    }

    /// The same network on the fastest kernel `isa` allows.
    pub fn with_isa(mut self, isa: Isa) -> Self {
        self.kernel = DotKernel::for_isa(isa, &[DEPTH_INPUTS, HIDDEN]);
        self
    }

    /// Bytes of weights and scales.
    pub fn size_bytes(&self) -> usize {
        let f32s =
            self.l1_state.len() + self.b1.len() + self.b2.len() + self.l3.len() + self.b3.len();
        self.l1_depth.bytes() + self.l2.bytes() + 4 * f32s
    }

    pub fn infer_raw(&self, input: &NetworkInput) -> [f32; OUTPUTS] {
        let mut depth = [0u8; DEPTH_INPUTS];
        for (q, &x) in depth.iter_mut().zip(&input.depth) {
            // Rounds half up (x >= 0); f32::round would be a libm call per pixel on
            // baseline x86-64.
            *q = (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        }
        let mut h1 = [0.0f32; HIDDEN];
        for first in (0..HIDDEN).step_by(ROW_BLOCK) {
            let acc = self.kernel.dot_rows(&depth, self.l1_depth.block(first));
            for (r, &a) in acc.iter().enumerate() {
                let j = first + r;
                let state = &self.l1_state[j * STATE_INPUTS..(j + 1) * STATE_INPUTS];
                let pre = a as f32 * (self.l1_depth.scales[j] * (1.0 / 255.0))
                    + dot(state, &input.state)
                    + self.b1[j];
                h1[j] = pre.max(0.0);
            }
        }
        let h1_max = h1.iter().fold(0.0f32, |m, &h| m.max(h));
        let mut h2 = [0.0f32; HIDDEN];
        if h1_max > 0.0 {
            let to_q = 255.0 / h1_max;
            let mut h1_q = [0u8; HIDDEN];
            for (q, &h) in h1_q.iter_mut().zip(&h1) {
                *q = (h * to_q + 0.5).min(255.0) as u8;
            }
            let from_q = h1_max / 255.0;
            for first in (0..HIDDEN).step_by(ROW_BLOCK) {
                let acc = self.kernel.dot_rows(&h1_q, self.l2.block(first));
                for (r, &a) in acc.iter().enumerate() {
                    let j = first + r;
                    h2[j] = (a as f32 * (self.l2.scales[j] * from_q) + self.b2[j]).max(0.0);
                }
            }
        } else {
            for (h, &b) in h2.iter_mut().zip(&self.b2) {
                *h = b.max(0.0);
            }
        }
        let mut raw = [0.0f32; OUTPUTS];
        for (j, z) in raw.iter_mut().enumerate() {
            *z = dot(&self.l3[j * HIDDEN..(j + 1) * HIDDEN], &h2) + self.b3[j];
        }
        raw
    }

    pub fn infer(&self, input: &NetworkInput) -> LearnedCost {
        self.mapping.apply(self.infer_raw(input))
    }
}
