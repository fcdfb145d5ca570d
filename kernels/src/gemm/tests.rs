use rand::{Rng, SeedableRng};

use super::*;

fn data(len: usize, seed: u64) -> Vec<f32> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect()
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|x| x.to_bits()).collect()
}

/// Shapes around every tile edge, K across the K block and N across the N block, with last
/// panels of every vector count (48 = three AVX-512 vectors, 100 = 64 + two and a quarter), and
/// one-tile products (a `b` read in place) over several K blocks with a narrow last panel.
const SHAPES: [(usize, usize, usize); 13] = [
    (1, 1, 1),
    (3, 5, 7),
    (6, 200, 16),
    (17, 300, 33),
    (13, 513, 70),
    (70, 27, 200),
    (5, 40, 600),
    (9, 0, 4),
    (40, 600, 3),
    (25, 33, 48),
    (31, 270, 100),
    (1, 300, 200),
    (6, 513, 130),
];

/// The four operand layouts: each of `a` and `b` row-major or a transposed view of a row-major
/// buffer, as the backward passes use them.
fn views<'a>(
    a: &'a [f32],
    b: &'a [f32],
    m: usize,
    k: usize,
    n: usize,
    layout: usize,
) -> (MatRef<'a>, MatRef<'a>) {
    let a = if layout & 1 == 0 { MatRef::row_major(a, m, k) } else { MatRef::row_major(a, k, m).t() };
    let b = if layout & 2 == 0 { MatRef::row_major(b, k, n) } else { MatRef::row_major(b, n, k).t() };
    (a, b)
}

#[test]
fn every_path_equals_the_reference_bit_for_bit() {
    for (m, k, n) in SHAPES {
        let (a, b) = (data(m * k, 1), data(k * n, 2));
        for layout in 0..4 {
            let (a_view, b_view) = views(&a, &b, m, k, n, layout);
            let mut expect = vec![f32::NAN; m * n];
            gemm_reference(a_view, b_view, Epilogue::NONE, &mut expect);
            for isa in isa::available() {
                let mut got = vec![f32::NAN; m * n];
                gemm_on(isa, a_view, b_view, &mut got);
                assert_eq!(
                    bits(&got),
                    bits(&expect),
                    "{} differs at {m}x{k}x{n} (layout {layout})",
                    isa.name()
                );
                let fresh = product_on(isa, a_view, b_view, Epilogue::NONE);
                assert_eq!(bits(&fresh), bits(&expect), "{} product at {m}x{k}x{n}", isa.name());
            }
        }
    }
}

/// The fused bias and ReLU give the bits of the plain product followed by a separate `+ bias` and
/// burn's ReLU, on every path; with NaN and signed zeros among the outputs.
#[test]
fn the_epilogue_equals_the_separate_passes() {
    for (m, k, n) in SHAPES {
        let (mut a, b, bias) = (data(m * k, 3), data(k * n, 4), data(n, 5));
        if m * k > 2 {
            a[1] = f32::NAN;
        }
        let (a_view, b_view) = views(&a, &b, m, k, n, 0);
        let mut plain = vec![0.0; m * n];
        gemm_reference(a_view, b_view, Epilogue::NONE, &mut plain);
        for relu_on in [false, true] {
            let expect: Vec<f32> = plain
                .iter()
                .enumerate()
                .map(|(i, &y)| {
                    let y = y + bias[i % n];
                    if relu_on { relu(y) } else { y }
                })
                .collect();
            let epilogue = Epilogue { bias: Some(&bias), relu: relu_on };
            for isa in isa::available() {
                let got = product_on(isa, a_view, b_view, epilogue);
                assert_eq!(bits(&got), bits(&expect), "{} at {m}x{k}x{n}, relu {relu_on}", isa.name());
            }
        }
    }
    assert_eq!(relu(-0.0).to_bits(), 0.0f32.to_bits());
    assert!(relu(f32::NAN).is_nan());
}

#[test]
fn large_products_split_over_threads_give_the_same_bits() {
    let (m, k, n) = (300, 260, 50);
    let (a, b) = (data(m * k, 3), data(k * n, 4));
    let (a, b) = (MatRef::row_major(&a, m, k), MatRef::row_major(&b, k, n));
    let mut expect = vec![0.0; m * n];
    gemm_reference(a, b, Epilogue::NONE, &mut expect);
    let mut got = vec![0.0; m * n];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    pool.install(|| gemm(a, b, &mut got));
    assert_eq!(bits(&got), bits(&expect));
}

#[test]
#[should_panic(expected = "inner dimensions differ")]
fn mismatched_shapes_are_refused() {
    let x = [0.0f32; 6];
    gemm(MatRef::row_major(&x, 2, 3), MatRef::row_major(&x, 2, 3), &mut [0.0; 9]);
}

#[test]
#[should_panic(expected = "a bias of 2 for 3 output columns")]
fn a_bias_of_the_wrong_length_is_refused() {
    let x = [0.0f32; 9];
    product(
        MatRef::row_major(&x, 2, 3),
        MatRef::row_major(&x, 3, 3),
        Epilogue { bias: Some(&x[..2]), relu: false },
    );
}
