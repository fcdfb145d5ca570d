//! FOCAL (Li et al., ICLR 2021) on the CSRO backbone (docs/methods.md §2.2): exactly CSRO's encoder
//! and DML term without CLUB, no Bellman gradient, BRAC unchanged, evaluated with the standard
//! online (prior) protocol. With `mb_replace = False` (as in CSRO) the DML has no positive pairs;
//! FOCAL-ICLR's HEAD uses `mb_replace = True`.

use super::csro;
use super::MethodSpec;
use super::csro::encoder_switches;
use crate::backbone::Protocol;

/// FOCAL: distance metric learning only.
pub const SPEC: MethodSpec = MethodSpec {
    name: "focal",
    paper_name: "focal",
    description: "FOCAL: mean tanh encoder trained by the distance-metric loss only; online prior protocol",
    section: "docs/methods.md §2",
    default_protocol: Protocol::Online,
    pretrains: false,
    sections: csro::SECTIONS,
    logs: csro::LOGS,
    configure: |cfg| encoder_switches(cfg, false, true, false),
    build: csro::build,
};
