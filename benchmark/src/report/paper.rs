//! The CSRO paper's published numbers (Gao et al., "Context Shift Reduction for Offline
//! Meta-Reinforcement Learning", NeurIPS 2023), printed beside ours as reference data. They are
//! never an output of omrl.
//!
//! Mapping of the paper's columns to our protocols: Table 2's "w/ Np" is `np` (docs/protocols.md §4.3) and
//! "w/o Np" is `online` (§4.2); Table 1's "context A" (the behaviour policy's offline data as
//! context, no context shift) is `offline` (§4.4) and its "context B" repeats Table 2's w/o Np.

use omrl_agents::protocol::Protocol;
use serde::Serialize;

use crate::train::TestProtocol;

/// One published mean ± std.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperValue {
    /// Published mean return.
    pub mean: f64,
    /// Published standard deviation.
    pub std: f64,
    /// Where in the paper.
    pub source: &'static str,
}

const NP: TestProtocol = TestProtocol::Reference(Protocol::Np);
const ONLINE: TestProtocol = TestProtocol::Reference(Protocol::Online);
const OFFLINE: TestProtocol = TestProtocol::Reference(Protocol::Offline);
const IDAQ: TestProtocol = TestProtocol::Idaq;
const TABLE_2: &str = "CSRO paper Table 2";
const TABLE_1: &str = "CSRO paper Table 1 (context A)";
const VS_IDAQ: &str = "CSRO paper appendix, CSRO vs IDAQ table";
const SPARSE: &str = "CSRO paper appendix, Sparse-Point-Robot table";
const SETTINGS: &str = "CSRO paper appendix, IDAQ settings table";

/// Every published number: (method, family, protocol, mean, std, source). IDAQ's rows are the
/// `focal` runs (IDAQ trains as FOCAL, docs/methods.md §5) under IDAQ's collection; FOCAL and
/// OffPearl on Sparse-Point-Robot are read as their standard online protocol, CSRO's as Np
/// (the appendix says CSRO collects with Np).
const PUBLISHED: &[(&str, &str, TestProtocol, f64, f64, &str)] = &[
    ("csro", "point-robot", NP, -6.4, 0.8, TABLE_2),
    ("csro", "point-robot", ONLINE, -9.2, 0.6, TABLE_2),
    ("csro", "cheetah-vel", NP, -48.4, 3.9, TABLE_2),
    ("csro", "cheetah-vel", ONLINE, -68.5, 13.9, TABLE_2),
    ("csro", "walker-rand-params", NP, 344.2, 38.0, TABLE_2),
    ("csro", "walker-rand-params", ONLINE, 319.7, 38.4, TABLE_2),
    ("focal", "point-robot", NP, -11.8, 1.6, TABLE_2),
    ("focal", "point-robot", ONLINE, -14.9, 1.1, TABLE_2),
    ("focal", "cheetah-vel", NP, -60.9, 5.7, TABLE_2),
    ("focal", "cheetah-vel", ONLINE, -69.5, 9.6, TABLE_2),
    ("focal", "walker-rand-params", NP, 253.3, 42.7, TABLE_2),
    ("focal", "walker-rand-params", ONLINE, 247.5, 29.4, TABLE_2),
    ("offpearl", "point-robot", NP, -17.0, 1.6, TABLE_2),
    ("offpearl", "point-robot", ONLINE, -17.8, 1.5, TABLE_2),
    ("offpearl", "cheetah-vel", NP, -133.7, 18.9, TABLE_2),
    ("offpearl", "cheetah-vel", ONLINE, -162.8, 28.8, TABLE_2),
    ("offpearl", "walker-rand-params", NP, 284.5, 30.9, TABLE_2),
    ("offpearl", "walker-rand-params", ONLINE, 262.0, 24.5, TABLE_2),
    ("corro", "point-robot", NP, -7.8, 1.9, TABLE_2),
    ("corro", "point-robot", ONLINE, -10.5, 3.0, TABLE_2),
    ("corro", "cheetah-vel", NP, -65.6, 9.3, TABLE_2),
    ("corro", "cheetah-vel", ONLINE, -92.1, 23.2, TABLE_2),
    ("corro", "walker-rand-params", NP, 312.5, 46.6, TABLE_2),
    ("corro", "walker-rand-params", ONLINE, 275.2, 73.9, TABLE_2),
    ("borel", "point-robot", NP, -21.6, 3.9, TABLE_2),
    ("borel", "point-robot", ONLINE, -23.2, 5.8, TABLE_2),
    ("borel", "cheetah-vel", NP, -90.1, 28.3, TABLE_2),
    ("borel", "cheetah-vel", ONLINE, -56.1, 10.7, TABLE_2),
    ("borel", "walker-rand-params", NP, 260.6, 40.2, TABLE_2),
    ("borel", "walker-rand-params", ONLINE, 245.8, 32.9, TABLE_2),
    ("focal", "point-robot", OFFLINE, -4.4, 0.1, TABLE_1),
    ("focal", "cheetah-vel", OFFLINE, -45.7, 2.7, TABLE_1),
    ("offpearl", "point-robot", OFFLINE, -5.1, 0.1, TABLE_1),
    ("offpearl", "cheetah-vel", OFFLINE, -123.0, 11.5, TABLE_1),
    ("focal", "point-robot", IDAQ, -5.2, 0.1, VS_IDAQ),
    ("focal", "cheetah-vel", IDAQ, -60.9, 6.5, VS_IDAQ),
    ("focal", "walker-rand-params", IDAQ, 297.0, 23.6, VS_IDAQ),
    ("csro", "sparse-point-robot", NP, 0.8, 0.1, SPARSE),
    ("focal", "sparse-point-robot", ONLINE, 0.8, 0.1, SPARSE),
    ("offpearl", "sparse-point-robot", ONLINE, 0.6, 0.1, SPARSE),
    ("focal", "sparse-point-robot", IDAQ, 6.5, 0.3, SPARSE),
    ("focal", "sparse-point-robot-idaq-a", IDAQ, 0.4, 0.1, SETTINGS),
    ("focal", "sparse-point-robot-idaq-b", IDAQ, 1.1, 0.8, SETTINGS),
    ("focal", "sparse-point-robot-idaq-c", IDAQ, 1.3, 0.2, SETTINGS),
];

/// The paper's number for `method` on `family` under `protocol`, if it published one: the
/// number of the method's `paper_name` (a variant is held to the method the paper ran).
pub fn paper_value(method: &str, family: &str, protocol: TestProtocol) -> Option<PaperValue> {
    let method = omrl_agents::methods::method_by_name(method).map_or(method, |spec| spec.paper_name);
    PUBLISHED
        .iter()
        .find(|&&(m, f, p, ..)| (m, f, p) == (method, family, protocol))
        .map(|&(_, _, _, mean, std, source)| PaperValue { mean, std, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_robot_csro_numbers_are_table_2s() {
        let np = paper_value("csro", "point-robot", NP).unwrap();
        assert_eq!((np.mean, np.std), (-6.4, 0.8));
        let online = paper_value("csro", "point-robot", ONLINE).unwrap();
        assert_eq!((online.mean, online.std), (-9.2, 0.6));
        assert!(paper_value("csro", "point-robot", OFFLINE).is_none());
        assert!(paper_value("csro", "hopper-rand-params", NP).is_none());
        // A variant is held to the paper's method: CORRO with reward-noise negatives to CORRO.
        assert_eq!(paper_value("corro-rr", "point-robot", NP), paper_value("corro", "point-robot", NP));
        assert!(paper_value("corro-rr", "point-robot", NP).is_some());
        // and OffPearl's deterministic form to OffPearl.
        assert_eq!(paper_value("offpearl-det", "point-robot", OFFLINE).unwrap().mean, -5.1);
    }

    #[test]
    fn other_tables_are_found() {
        let sparse = paper_value("csro", "sparse-point-robot", NP).unwrap();
        assert_eq!((sparse.mean, sparse.std), (0.8, 0.1));
        assert!(paper_value("csro", "sparse-point-robot", ONLINE).is_none());
        assert_eq!(paper_value("focal", "cheetah-vel", OFFLINE).unwrap().mean, -45.7);
        assert_eq!(paper_value("borel", "walker-rand-params", ONLINE).unwrap().std, 32.9);
        assert_eq!(paper_value("focal", "sparse-point-robot", IDAQ).unwrap().mean, 6.5);
        assert_eq!(paper_value("focal", "sparse-point-robot-idaq-b", IDAQ).unwrap().std, 0.8);
        let mut keys: Vec<_> = PUBLISHED.iter().map(|&(m, f, p, ..)| (m, f, p.to_string())).collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), PUBLISHED.len(), "one number per (method, family, protocol)");
    }
}
