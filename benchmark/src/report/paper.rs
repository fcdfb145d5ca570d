//! The CSRO paper's published numbers (NeurIPS 2023, `shared/paper/csro-neurips2023.tex`), printed
//! beside ours as reference data. They are never an output of omrl.
//!
//! Mapping of the paper's columns to our protocols: Table 2's "w/ Np" is `np` (§4.3) and
//! "w/o Np" is `online` (§4.2); Table 1's "context A" (the behaviour policy's offline data as
//! context, no context shift) is `offline` (§4.4) and its "context B" repeats Table 2's w/o Np.

use omrl_agents::protocol::Protocol;
use serde::Serialize;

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

/// Table 2 ("online test phase"): (method, family, [w/ Np mean, std, w/o Np mean, std]).
const TABLE_2: &[(&str, &str, [f64; 4])] = &[
    ("csro", "point-robot", [-6.4, 0.8, -9.2, 0.6]),
    ("csro", "cheetah-vel", [-48.4, 3.9, -68.5, 13.9]),
    ("csro", "walker-rand-params", [344.2, 38.0, 319.7, 38.4]),
    ("focal", "point-robot", [-11.8, 1.6, -14.9, 1.1]),
    ("focal", "cheetah-vel", [-60.9, 5.7, -69.5, 9.6]),
    ("focal", "walker-rand-params", [253.3, 42.7, 247.5, 29.4]),
    ("offpearl", "point-robot", [-17.0, 1.6, -17.8, 1.5]),
    ("offpearl", "cheetah-vel", [-133.7, 18.9, -162.8, 28.8]),
    ("offpearl", "walker-rand-params", [284.5, 30.9, 262.0, 24.5]),
    ("corro", "point-robot", [-7.8, 1.9, -10.5, 3.0]),
    ("corro", "cheetah-vel", [-65.6, 9.3, -92.1, 23.2]),
    ("corro", "walker-rand-params", [312.5, 46.6, 275.2, 73.9]),
    ("borel", "point-robot", [-21.6, 3.9, -23.2, 5.8]),
    ("borel", "cheetah-vel", [-90.1, 28.3, -56.1, 10.7]),
    ("borel", "walker-rand-params", [260.6, 40.2, 245.8, 32.9]),
];

/// Table 1's context A (offline data as context): (method, family, [mean, std]).
const TABLE_1_CONTEXT_A: &[(&str, &str, [f64; 2])] = &[
    ("focal", "point-robot", [-4.4, 0.1]),
    ("focal", "cheetah-vel", [-45.7, 2.7]),
    ("offpearl", "point-robot", [-5.1, 0.1]),
    ("offpearl", "cheetah-vel", [-123.0, 11.5]),
];

/// The appendix's Sparse-Point-Robot table: CSRO, whose text says it collects context with Np.
const SPARSE_CSRO_NP: [f64; 2] = [0.8, 0.1];

/// The numbers `table` lists for `method` on `family`.
fn lookup<T: Copy>(table: &[(&str, &str, T)], method: &str, family: &str) -> Option<T> {
    table.iter().find(|&&(m, f, _)| (m, f) == (method, family)).map(|&(_, _, t)| t)
}

/// The paper's number for `method` on `family` under `protocol`, if it published one.
pub fn paper_value(method: &str, family: &str, protocol: Protocol) -> Option<PaperValue> {
    let value = |[mean, std]: [f64; 2], source| PaperValue { mean, std, source };
    match protocol {
        Protocol::Np if (method, family) == ("csro", "sparse-point-robot") => {
            Some(value(SPARSE_CSRO_NP, "CSRO paper appendix, Sparse-Point-Robot table"))
        }
        Protocol::Np | Protocol::Online => {
            let [np, np_std, online, online_std] = lookup(TABLE_2, method, family)?;
            let pair = if protocol == Protocol::Np { [np, np_std] } else { [online, online_std] };
            Some(value(pair, "CSRO paper Table 2"))
        }
        Protocol::Offline => {
            Some(value(lookup(TABLE_1_CONTEXT_A, method, family)?, "CSRO paper Table 1 (context A)"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_robot_csro_numbers_are_table_2s() {
        let np = paper_value("csro", "point-robot", Protocol::Np).unwrap();
        assert_eq!((np.mean, np.std), (-6.4, 0.8));
        let online = paper_value("csro", "point-robot", Protocol::Online).unwrap();
        assert_eq!((online.mean, online.std), (-9.2, 0.6));
        assert!(paper_value("csro", "point-robot", Protocol::Offline).is_none());
        assert!(paper_value("csro", "hopper-rand-params", Protocol::Np).is_none());
    }

    #[test]
    fn other_tables_are_found() {
        let sparse = paper_value("csro", "sparse-point-robot", Protocol::Np).unwrap();
        assert_eq!((sparse.mean, sparse.std), (0.8, 0.1));
        assert!(paper_value("csro", "sparse-point-robot", Protocol::Online).is_none());
        assert_eq!(paper_value("focal", "cheetah-vel", Protocol::Offline).unwrap().mean, -45.7);
        assert_eq!(paper_value("borel", "walker-rand-params", Protocol::Online).unwrap().std, 32.9);
    }
}
