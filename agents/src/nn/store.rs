//! Saving and loading module weights as SafeTensors files (burn-store's `SafetensorsStore`),
//! for the behaviour-policy weights the reference dumps at every checkpoint
//! (docs/dataset.md §2.3 (c)) and for any trained omrl network.

use std::path::Path;

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore, SafetensorsStoreError};

/// A failure to save or load weights.
#[derive(Debug, thiserror::Error)]
#[error("weights file {path}: {source}")]
pub struct WeightsError {
    /// The file involved.
    pub path: String,
    /// What went wrong (I/O, format, a missing tensor or a shape mismatch).
    #[source]
    pub source: SafetensorsStoreError,
}

/// Writes every float parameter of `module` to `path`, named by its path in the module
/// (e.g. `layers.0.weight`).
pub fn save_weights<M: Module>(module: &M, path: &Path) -> Result<(), WeightsError> {
    let mut store = SafetensorsStore::from_file(path);
    module.save_into(&mut store).map_err(|source| WeightsError { path: path.display().to_string(), source })
}

/// Loads the parameters in `path` into `module`, which must have the same structure (every
/// tensor present with the same shape; anything else is an error). Training state (autodiff,
/// gradient tracking) is the module's own and is kept.
pub fn load_weights<M: Module>(module: &mut M, path: &Path) -> Result<(), WeightsError> {
    let mut store = SafetensorsStore::from_file(path);
    module
        .load_from(&mut store)
        .map(|_| ())
        .map_err(|source| WeightsError { path: path.display().to_string(), source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Mlp, MlpConfig, MlpInit};
    use burn::tensor::{Device, Tensor, TensorData};
    use omrl_sim::seeding::stream;

    fn out(net: &Mlp) -> Vec<f32> {
        let x = Tensor::from_data(TensorData::new(vec![0.3f32, -0.7, 1.1], [1, 3]), &Device::flex());
        net.valid().forward(x).into_data().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn round_trip_restores_outputs_exactly() {
        let dev = Device::flex().autodiff();
        let cfg = MlpConfig::new(3, &[16, 16], 4);
        let saved = cfg.init(MlpInit::Orthogonal, &mut stream(0, &["a"]), &dev);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("actor.safetensors");
        save_weights(&saved, &path).unwrap();
        let mut loaded = cfg.init(MlpInit::RLKIT, &mut stream(1, &["b"]), &dev);
        assert_ne!(out(&loaded), out(&saved));
        load_weights(&mut loaded, &path).unwrap();
        assert_eq!(out(&loaded), out(&saved));
        assert!(loaded.layers()[0].weight.val().is_require_grad(), "loading keeps training state");
    }

    #[test]
    fn shape_mismatch_is_an_error() {
        let dev = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.safetensors");
        save_weights(
            &MlpConfig::new(3, &[8], 4).init(MlpInit::Orthogonal, &mut stream(0, &["a"]), &dev),
            &path,
        )
        .unwrap();
        let mut other = MlpConfig::new(3, &[9], 4).init(MlpInit::Orthogonal, &mut stream(0, &["a"]), &dev);
        let err = load_weights(&mut other, &path).unwrap_err();
        assert!(err.to_string().contains("w.safetensors"), "{err}");
    }
}
