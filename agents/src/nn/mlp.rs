//! A fully connected network with runtime sizes, the building block of every network in omrl
//! (docs/dataset.md §2.2 for the SAC behaviour learner, docs/backbone.md §3.2 for the CSRO backbone).

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Device, Tensor};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{init, ops};

/// An elementwise nonlinearity applied after a layer of an [`Mlp`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// No nonlinearity (a linear output layer).
    Identity,
    /// `max(x, 0)`: every hidden layer in the reference (docs/dataset.md §2.2, docs/backbone.md §3.2).
    Relu,
    /// `tanh(x)`: the CSRO context-encoder and CLUB outputs (docs/backbone.md §3.2).
    Tanh,
}

impl Activation {
    /// Applies the nonlinearity.
    pub fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Self::Identity => x,
            Self::Relu => burn::tensor::activation::relu(x),
            Self::Tanh => ops::tanh(x),
        }
    }
}

/// How an [`Mlp`]'s parameters are initialised. Every variant draws from the RNG passed to
/// [`MlpConfig::init`], never from burn's RNG.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MlpInit {
    /// pytorch_sac's `weight_init` (docs/dataset.md §2.2): orthogonal weights
    /// ([`init::orthogonal_weight`], gain 1) and zero biases on every layer.
    Orthogonal,
    /// rlkit's `Mlp` init (docs/backbone.md §3.2, docs/paper-vs-code.md §6.32): hidden weights by `fanin_init`
    /// (`U(±1/√out_features)`, [`init::fanin_weight`]), hidden biases 0.1, and the last layer's
    /// weight and bias `U(±last_layer_bound)` (3e-3; the policy heads use 1e-3).
    FanIn {
        /// Half-width of the last layer's uniform init.
        last_layer_bound: f64,
    },
    /// PyTorch's `nn.Linear` default on every layer: weight and bias `U(±1/√in_features)`
    /// (VariBAD's and BOReL's embeddings, heads and decoders, docs/methods.md §4.1–§4.2).
    Torch,
    /// mbrl-lib's `truncated_normal_init` on every layer (its `GaussianMLP`, docs/methods.md
    /// §10.2): weights `N(0, (1/(2√in_features))²)` truncated to ±2σ ([`init::truncated_normal`]),
    /// biases 0.
    TruncatedNormal,
}

impl MlpInit {
    /// rlkit's init with its default last-layer bound `init_w = 3e-3` (docs/backbone.md §3.2).
    pub const RLKIT: Self = Self::FanIn { last_layer_bound: 3e-3 };

    /// Weight (`[in, out]`) and bias of an `inp → out` layer; `last` marks the output layer.
    fn layer(self, inp: usize, out: usize, last: bool, rng: &mut impl Rng) -> (Vec<f32>, Vec<f32>) {
        match self {
            Self::Orthogonal => (init::orthogonal_weight(inp, out, rng), vec![0.0; out]),
            Self::FanIn { last_layer_bound } if last => {
                let w = init::uniform(inp * out, last_layer_bound, rng);
                (w, init::uniform(out, last_layer_bound, rng))
            }
            Self::FanIn { .. } => (init::fanin_weight(inp, out, rng), vec![0.1; out]),
            Self::Torch => {
                let bound = 1.0 / (inp as f64).sqrt();
                (init::uniform(inp * out, bound, rng), init::uniform(out, bound, rng))
            }
            Self::TruncatedNormal => {
                let std = 0.5 / (inp as f64).sqrt();
                (init::truncated_normal(inp * out, std, rng), vec![0.0; out])
            }
        }
    }
}

/// The shape of an [`Mlp`]: sizes and nonlinearities.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpConfig {
    /// Input width.
    pub input: usize,
    /// Width of each hidden layer, in order (may be empty: a single linear layer).
    pub hidden: Vec<usize>,
    /// Output width.
    pub output: usize,
    /// Nonlinearity after every hidden layer.
    pub hidden_activation: Activation,
    /// Nonlinearity after the output layer.
    pub output_activation: Activation,
}

impl MlpConfig {
    /// ReLU hidden layers and a linear output, the reference's default (docs/dataset.md §2.2, docs/backbone.md §3.2).
    pub fn new(input: usize, hidden: &[usize], output: usize) -> Self {
        Self {
            input,
            hidden: hidden.to_vec(),
            output,
            hidden_activation: Activation::Relu,
            output_activation: Activation::Identity,
        }
    }

    /// The same shape with `activation` after the output layer.
    pub fn with_output_activation(mut self, activation: Activation) -> Self {
        self.output_activation = activation;
        self
    }

    /// The same shape with `activation` after every hidden layer.
    pub fn with_hidden_activation(mut self, activation: Activation) -> Self {
        self.hidden_activation = activation;
        self
    }

    /// Builds the network on `device` (use an autodiff device for a trained network), drawing
    /// every parameter from `rng` layer by layer, weight before bias.
    pub fn init(&self, init: MlpInit, rng: &mut impl Rng, device: &Device) -> Mlp {
        let widths: Vec<usize> =
            std::iter::once(self.input).chain(self.hidden.iter().copied()).chain([self.output]).collect();
        let count = widths.len() - 1;
        let layers = widths
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let (weight, bias) = init.layer(w[0], w[1], i + 1 == count, rng);
                let weight = init::param(weight, [w[0], w[1]], rng, device);
                Linear { weight, bias: Some(init::param(bias, [w[1]], rng, device)) }
            })
            .collect();
        Mlp { layers, hidden_activation: self.hidden_activation, output_activation: self.output_activation }
    }
}

/// One linear layer's parameters on the host, as a behaviour checkpoint stores them
/// (docs/dataset.md §2.4 "Policy files"): `weight` row-major `[input, output]`, `bias` `[output]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerWeights {
    /// Input width.
    pub input: usize,
    /// Output width.
    pub output: usize,
    /// `[input, output]`, row-major.
    pub weight: Vec<f32>,
    /// `[output]`.
    pub bias: Vec<f32>,
}

impl MlpConfig {
    /// The network of this shape with the given parameters, on `device` (docs/dataset.md §2.3
    /// (c): a stored behaviour actor). Errors, naming the layer: another layer count, a layer of
    /// another shape, or a value that is not finite.
    pub fn from_weights(&self, layers: &[LayerWeights], device: &Device) -> Result<Mlp, String> {
        let widths: Vec<usize> =
            std::iter::once(self.input).chain(self.hidden.iter().copied()).chain([self.output]).collect();
        if layers.len() + 1 != widths.len() {
            return Err(format!(
                "{} layers given for a network of {} layers",
                layers.len(),
                widths.len() - 1
            ));
        }
        let layers = layers
            .iter()
            .zip(widths.windows(2))
            .enumerate()
            .map(|(i, (l, w))| {
                let fits = (l.input, l.output) == (w[0], w[1])
                    && l.weight.len() == w[0] * w[1]
                    && l.bias.len() == w[1];
                if !fits {
                    return Err(format!(
                        "layer {i} is {}×{} ({} weights, {} biases), the network needs {}×{}",
                        l.input,
                        l.output,
                        l.weight.len(),
                        l.bias.len(),
                        w[0],
                        w[1]
                    ));
                }
                if l.weight.iter().chain(&l.bias).any(|v| !v.is_finite()) {
                    return Err(format!("layer {i} has a non-finite value"));
                }
                let data = |values: &[f32], dims: &[usize]| {
                    burn::tensor::TensorData::new(values.to_vec(), dims.to_vec())
                };
                Ok(Linear {
                    weight: burn::module::Param::from_data(data(&l.weight, &[w[0], w[1]]), device),
                    bias: Some(burn::module::Param::from_data(data(&l.bias, &[w[1]]), device)),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Mlp {
            layers,
            hidden_activation: self.hidden_activation,
            output_activation: self.output_activation,
        })
    }
}

/// A multilayer perceptron `x → act(x·W₁ + b₁) → … → out_act(h·Wₙ + bₙ)` (
/// docs/dataset.md §2.2 `utils.mlp`, docs/backbone.md §3.2 rlkit `Mlp`). Build it with [`MlpConfig::init`].
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    #[module(skip)]
    hidden_activation: Activation,
    #[module(skip)]
    output_activation: Activation,
}

impl Mlp {
    /// Applies the network to a batch `[B, input]`, giving `[B, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |h, (i, layer)| {
            match if i == last { self.output_activation } else { self.hidden_activation } {
                Activation::Relu => ops::linear_relu(h, layer),
                act => act.apply(ops::linear(h, layer)),
            }
        })
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.layers[0].weight.shape().dims::<2>()[0]
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].weight.shape().dims::<2>()[1]
    }

    /// The linear layers, input side first.
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }

    /// Every layer's parameters on the host, input side first ([`MlpConfig::from_weights`]
    /// rebuilds the network from them).
    pub fn host_weights(&self) -> Vec<LayerWeights> {
        self.layers
            .iter()
            .map(|l| {
                let [input, output] = l.weight.shape().dims::<2>();
                let bias = l.bias.as_ref().map_or_else(|| vec![0.0; output], |b| super::host(b.val()));
                LayerWeights { input, output, weight: super::host(l.weight.val()), bias }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::TensorData;

    use super::*;
    use omrl_sim::seeding::stream;

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn forward_matches_a_hand_computation() {
        let dev = Device::flex();
        let mut rng = stream(0, &["mlp"]);
        let net = MlpConfig::new(3, &[4], 2).init(MlpInit::Orthogonal, &mut rng, &dev);
        let x = [0.5f32, -1.0, 2.0];
        let y = values(net.forward(Tensor::from_data(TensorData::new(x.to_vec(), [1, 3]), &dev)));
        let w1 = values(net.layers()[0].weight.val());
        let w2 = values(net.layers()[1].weight.val());
        let h: Vec<f32> =
            (0..4).map(|o| (0..3).map(|i| x[i] * w1[i * 4 + o]).sum::<f32>().max(0.0)).collect();
        for o in 0..2 {
            let expect: f32 = (0..4).map(|i| h[i] * w2[i * 2 + o]).sum();
            assert!((y[o] - expect).abs() < 1e-5, "{} vs {expect}", y[o]);
        }
        assert_eq!((net.input_dim(), net.output_dim()), (3, 2));
    }

    #[test]
    fn host_weights_rebuild_the_same_network_and_other_shapes_are_refused() {
        let cfg = MlpConfig::new(3, &[5, 4], 2).with_output_activation(Activation::Tanh);
        let net = cfg.init(MlpInit::RLKIT, &mut stream(9, &["m"]), &Device::flex());
        let weights = net.host_weights();
        assert_eq!(weights.iter().map(|l| (l.input, l.output)).collect::<Vec<_>>(), [(3, 5), (5, 4), (4, 2)]);
        let back = cfg.from_weights(&weights, &Device::flex()).unwrap();
        let x = || {
            Tensor::from_data(
                TensorData::new(vec![0.2f32, -0.9, 1.4, 3.0, 0.0, -2.0], [2, 3]),
                &Device::flex(),
            )
        };
        assert_eq!(values(back.forward(x())), values(net.forward(x())));
        let e = MlpConfig::new(3, &[5, 5], 2).from_weights(&weights, &Device::flex()).unwrap_err();
        assert!(e.contains("layer 1 is 5×4"), "{e}");
        assert!(
            MlpConfig::new(3, &[5], 2)
                .from_weights(&weights, &Device::flex())
                .unwrap_err()
                .contains("3 layers")
        );
    }

    #[test]
    fn orthogonal_init_has_zero_biases() {
        let net =
            MlpConfig::new(2, &[8, 8], 3).init(MlpInit::Orthogonal, &mut stream(1, &["m"]), &Device::flex());
        for layer in net.layers() {
            assert!(values(layer.bias.as_ref().unwrap().val()).iter().all(|&b| b == 0.0));
        }
    }

    #[test]
    fn rlkit_init_bounds_and_biases() {
        let net =
            MlpConfig::new(5, &[200, 200], 7).init(MlpInit::RLKIT, &mut stream(2, &["m"]), &Device::flex());
        let l = net.layers();
        // Hidden layers: U(±1/√out_features) = U(±1/√200) ≈ ±0.0707, bias 0.1.
        for layer in &l[..2] {
            let w = values(layer.weight.val());
            let max = w.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            assert!(max <= 200f32.sqrt().recip() && max > 0.06, "hidden max |w| = {max}");
            assert!(values(layer.bias.as_ref().unwrap().val()).iter().all(|&b| b == 0.1));
        }
        // Last layer: weights and biases U(±3e-3).
        let w = values(l[2].weight.val());
        let b = values(l[2].bias.as_ref().unwrap().val());
        assert!(w.iter().chain(&b).all(|x| x.abs() <= 3e-3));
        assert!(w.iter().any(|x| x.abs() > 2e-3));
    }

    #[test]
    fn hidden_activation_is_applied() {
        let dev = Device::flex();
        let relu = MlpConfig::new(2, &[16], 1);
        let tanh = relu.clone().with_hidden_activation(Activation::Tanh);
        let (a, b) = (
            relu.init(MlpInit::Orthogonal, &mut stream(4, &["m"]), &dev),
            tanh.init(MlpInit::Orthogonal, &mut stream(4, &["m"]), &dev),
        );
        // Same weights; a large input saturates tanh but not ReLU.
        let x = || Tensor::from_data(TensorData::new(vec![50.0f32, -50.0], [1, 2]), &dev);
        let w2 = values(b.layers()[1].weight.val());
        let h = values(Activation::Tanh.apply(ops::linear(x(), &b.layers()[0])));
        let expect: f32 = h.iter().zip(&w2).map(|(h, w)| h * w).sum();
        assert!((values(b.forward(x()))[0] - expect).abs() < 1e-5);
        assert_ne!(values(a.forward(x())), values(b.forward(x())));
    }

    #[test]
    fn output_activation_is_applied() {
        let cfg = MlpConfig::new(2, &[16], 4).with_output_activation(Activation::Tanh);
        let net = cfg.init(MlpInit::Orthogonal, &mut stream(3, &["m"]), &Device::flex());
        let x = Tensor::from_data(TensorData::new(vec![30.0f32, -40.0], [1, 2]), &Device::flex());
        assert!(values(net.forward(x)).iter().all(|y| y.abs() <= 1.0));
    }
}
