//! Offline PEARL on the CSRO backbone (baselines.md §1.2), in its deterministic form
//! (`pearl_deterministic`, ERTRL's OfflinePearl, baselines.md §0): CSRO's tanh-mean encoder
//! trained by the Bellman error alone (Q1/Q2 see the un-detached z, the encoder steps after Q),
//! no KL, evaluated with the online prior protocol. The probabilistic product-of-Gaussians form
//! with its KL term is not built yet.

use super::csro;
use super::{MethodSpec, encoder_switches};
use crate::protocol::Protocol;

/// OffPearl, deterministic encoder.
pub const DETERMINISTIC: MethodSpec = MethodSpec {
    name: "offpearl-det",
    description: "Offline PEARL, deterministic form (ERTRL): mean tanh encoder trained by the Bellman error; online prior protocol",
    section: "baselines.md §0, §1.2 (pearl_deterministic)",
    default_protocol: Protocol::Online,
    configure: |cfg| encoder_switches(cfg, false, false, true),
    build: csro::build,
};
