//! `f32` matrix products whose bits do not depend on the CPU (docs/determinism.md §Matrix
//! products).
//!
//! **The contract.** `out[i][j]` is the FMA chain `acc ← fma(a[i][k], b[k][j], acc)` over
//! `k = 0, 1, …, K−1`, starting from `acc = 0.0`: one defined order, one rounding per step. Every
//! kernel path ([`Isa`]) computes exactly that chain for every output; they differ only in how many
//! outputs advance at once (SIMD lanes × rows of a register tile). K is cut into blocks of the fixed
//! [`KC`] for cache reuse, and the chain carries across blocks through the output itself (an `f32`
//! stored and reloaded is the same `f32`), so blocking does not change the order either. Threads
//! split rows of the output, never K. Block sizes are constants, not derived from the detected cache
//! sizes (which differ between CPUs of one ISA).
//!
//! **Layout.** Operands are strided views ([`MatRef`]) so transposes cost nothing; `b` is packed
//! once into column panels of the path's tile width, zero-padded, so the inner loop reads it
//! contiguously whatever its strides.

use rayon::prelude::*;

use crate::isa::{self, Isa};

/// The K block: the tile accumulates this many steps in registers before storing its outputs.
pub const KC: usize = 256;

/// The N block, in output columns: the packed `KC × NC` part of `b` (256 KiB) stays in L2 while
/// every row tile of a chunk passes over it.
pub const NC: usize = 256;

/// Products with fewer multiply-adds than this run on the calling thread.
const PARALLEL_WORK: usize = 1 << 18;

/// A strided, read-only `rows × cols` view of `f32`s: element `(i, j)` is
/// `data[i·row_stride + j·col_stride]`.
#[derive(Debug, Clone, Copy)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A view of `data`; panics if an element it names lies outside `data`.
    pub fn new(data: &'a [f32], rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> Self {
        if rows > 0 && cols > 0 {
            let last = (rows - 1) * row_stride + (cols - 1) * col_stride;
            assert!(
                last < data.len(),
                "a {rows}x{cols} view with strides ({row_stride}, {col_stride}) needs {} elements, got {}",
                last + 1,
                data.len()
            );
        }
        Self { data, rows, cols, row_stride, col_stride }
    }

    /// A row-major `rows × cols` view.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::new(data, rows, cols, cols, 1)
    }

    /// The transposed view (no copy).
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    fn at(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.row_stride + j * self.col_stride]
    }
}

/// `out = a · b`, row-major `[a.rows, b.cols]`, on the [`isa::active`] path.
pub fn gemm(a: MatRef, b: MatRef, out: &mut [f32]) {
    gemm_on(isa::active(), a, b, out);
}

/// `out = a · b` on the given path (panics if the CPU cannot run it). Every path gives the same bits.
pub fn gemm_on(isa: Isa, a: MatRef, b: MatRef, out: &mut [f32]) {
    assert_eq!(a.cols, b.rows, "inner dimensions differ: {}x{} · {}x{}", a.rows, a.cols, b.rows, b.cols);
    assert_eq!(
        out.len(),
        a.rows * b.cols,
        "output of {}x{} needs {} elements",
        a.rows,
        b.cols,
        a.rows * b.cols
    );
    assert!(isa.is_available(), "kernel path {} is not available on this CPU", isa.name());
    if out.is_empty() {
        return;
    }
    match isa {
        Isa::Portable => drive::<Portable>(a, b, out),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => drive::<x86::Avx2>(a, b, out),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => drive::<x86::Avx512>(a, b, out),
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx2 | Isa::Avx512 => unreachable!("not available off x86-64"),
    }
}

/// The reference: the contract written as three loops (tests compare every path against it).
pub fn gemm_reference(a: MatRef, b: MatRef, out: &mut [f32]) {
    for i in 0..a.rows {
        for j in 0..b.cols {
            out[i * b.cols + j] = (0..a.cols).fold(0.0f32, |acc, k| a.at(i, k).mul_add(b.at(k, j), acc));
        }
    }
}

/// One kernel path: a register tile of `ROWS` output rows × `2·LANES` output columns.
///
/// # Safety
/// `chunk` may only be called where the path [`Isa::is_available`].
unsafe trait Kernel {
    /// Output rows per register tile.
    const ROWS: usize;
    /// Output columns per register tile.
    const COLS: usize;

    /// Computes output rows `rows` of `out` (which holds exactly those rows), reading the packed
    /// panels of `b`.
    ///
    /// # Safety
    /// The CPU must support the path; `packed` must be [`pack`]ed for `Self::COLS` and `k`.
    unsafe fn chunk(
        a: MatRef,
        packed: &[f32],
        k: usize,
        n: usize,
        rows: std::ops::Range<usize>,
        out: &mut [f32],
    );
}

/// Packs `b` (`K × N`) into `⌈N / cols⌉` panels, each `K × cols` row-major and zero-padded.
fn pack(b: MatRef, cols: usize) -> Vec<f32> {
    let panels = b.cols.div_ceil(cols);
    let mut packed = vec![0.0f32; panels * b.rows * cols];
    packed.par_chunks_exact_mut(b.rows * cols).enumerate().for_each(|(p, panel)| {
        let (j0, width) = (p * cols, cols.min(b.cols - p * cols));
        for (k, row) in panel.chunks_exact_mut(cols).enumerate() {
            if b.col_stride == 1 {
                let start = k * b.row_stride + j0;
                row[..width].copy_from_slice(&b.data[start..start + width]);
            } else {
                row[..width].iter_mut().enumerate().for_each(|(j, slot)| *slot = b.at(k, j0 + j));
            }
        }
    });
    packed
}

/// Packs `b`, then computes row blocks of the output on the rayon pool (rows only: each output's
/// chain is computed whole by one thread).
fn drive<K: Kernel>(a: MatRef, b: MatRef, out: &mut [f32]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    if k == 0 {
        out.fill(0.0);
        return;
    }
    let packed = pack(b, K::COLS);
    // About four row blocks per thread, of whole tiles, so both small and tall products keep every
    // thread busy (the split cannot change a result: each output is computed by one thread).
    let tiles = m.div_ceil(K::ROWS);
    let blocks = (4 * rayon::current_num_threads()).clamp(1, tiles);
    let block = tiles.div_ceil(blocks) * K::ROWS;
    let run = |(index, rows): (usize, &mut [f32])| {
        let start = index * block;
        // SAFETY: `gemm_on` checked that the CPU runs this path; `packed` was packed for it.
        unsafe { K::chunk(a, &packed, k, n, start..start + rows.len() / n, rows) }
    };
    if m * n * k < PARALLEL_WORK {
        out.chunks_mut(block * n).enumerate().for_each(run);
    } else {
        out.par_chunks_mut(block * n).enumerate().for_each(run);
    }
}

/// A SIMD vector of `f32` lanes for [`tile_rows`].
trait Lanes: Copy {
    const LANES: usize;
    /// # Safety
    /// The path's CPU features are present.
    unsafe fn splat(x: f32) -> Self;
    /// # Safety
    /// `p` points at `LANES` readable `f32`s; the path's CPU features are present.
    unsafe fn load(p: *const f32) -> Self;
    /// # Safety
    /// `p` points at `LANES` writable `f32`s; the path's CPU features are present.
    unsafe fn store(self, p: *mut f32);
    /// `a·b + acc` with one rounding, per lane.
    /// # Safety
    /// The path's CPU features are present.
    unsafe fn fma(a: Self, b: Self, acc: Self) -> Self;
}

/// The body every path shares: for each K block, each N block, each `ROWS`-row tile and each column
/// panel of the N block, load the tile's outputs (zero for the first K block), run the FMA chain
/// over the K block, store them.
///
/// # Safety
/// `V`'s CPU features are present (the caller is compiled with them so this inlines into SIMD).
#[inline(always)]
unsafe fn tile_rows<V: Lanes, const ROWS: usize>(
    a: MatRef,
    packed: &[f32],
    k: usize,
    n: usize,
    rows: std::ops::Range<usize>,
    out: &mut [f32],
) {
    let lanes = V::LANES;
    let cols = 2 * lanes;
    let panel_count = n.div_ceil(cols);
    let mut tile = [[0.0f32; 32]; ROWS];
    debug_assert!(cols <= 32);
    for k0 in (0..k).step_by(KC) {
        let kc = KC.min(k - k0);
        for p0 in (0..panel_count).step_by(NC / cols) {
            for r0 in (rows.start..rows.end).step_by(ROWS) {
                let live = ROWS.min(rows.end - r0);
                // Rows past the end repeat the last live row: computed, never stored.
                let a_rows: [*const f32; ROWS] = std::array::from_fn(|r| {
                    let i = r0 + r.min(live - 1);
                    unsafe { a.data.as_ptr().add(i * a.row_stride + k0 * a.col_stride) }
                });
                for p in p0..panel_count.min(p0 + NC / cols) {
                    let width = cols.min(n - p * cols);
                    for (r, t) in tile.iter_mut().enumerate().take(live) {
                        let o = (r0 - rows.start + r) * n + p * cols;
                        if k0 == 0 {
                            t[..cols].fill(0.0);
                        } else {
                            t[..width].copy_from_slice(&out[o..o + width]);
                        }
                    }
                    let panel = unsafe { packed.as_ptr().add((p * k + k0) * cols) };
                    unsafe {
                        let mut acc: [[V; 2]; ROWS] = std::array::from_fn(|r| {
                            let t = tile[r].as_ptr();
                            [V::load(t), V::load(t.add(lanes))]
                        });
                        for step in 0..kc {
                            let b0 = V::load(panel.add(step * cols));
                            let b1 = V::load(panel.add(step * cols + lanes));
                            for r in 0..ROWS {
                                let x = V::splat(*a_rows[r].add(step * a.col_stride));
                                acc[r][0] = V::fma(x, b0, acc[r][0]);
                                acc[r][1] = V::fma(x, b1, acc[r][1]);
                            }
                        }
                        for (r, pair) in acc.iter().enumerate() {
                            let t = tile[r].as_mut_ptr();
                            pair[0].store(t);
                            pair[1].store(t.add(lanes));
                        }
                    }
                    for (r, t) in tile.iter().enumerate().take(live) {
                        let o = (r0 - rows.start + r) * n + p * cols;
                        out[o..o + width].copy_from_slice(&t[..width]);
                    }
                }
            }
        }
    }
}

/// Eight plain `f32` lanes with `f32::mul_add`: the path every target has (on aarch64 LLVM turns
/// it into NEON FMAs; on x86-64 without FMA `mul_add` is a correctly rounded library call).
#[derive(Clone, Copy)]
struct Portable([f32; 8]);

impl Lanes for Portable {
    const LANES: usize = 8;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        Portable([x; 8])
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        Portable(unsafe { std::ptr::read_unaligned(p.cast::<[f32; 8]>()) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        unsafe { std::ptr::write_unaligned(p.cast::<[f32; 8]>(), self.0) }
    }
    #[inline(always)]
    unsafe fn fma(a: Self, b: Self, acc: Self) -> Self {
        Portable(std::array::from_fn(|l| a.0[l].mul_add(b.0[l], acc.0[l])))
    }
}

// SAFETY: plain Rust, valid on every CPU.
unsafe impl Kernel for Portable {
    const ROWS: usize = 4;
    const COLS: usize = 16;
    unsafe fn chunk(
        a: MatRef,
        packed: &[f32],
        k: usize,
        n: usize,
        rows: std::ops::Range<usize>,
        out: &mut [f32],
    ) {
        unsafe { tile_rows::<Portable, 4>(a, packed, k, n, rows, out) }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Kernel, Lanes, MatRef, tile_rows};

    /// One x86 path: its vector type and intrinsics, its tile and the features `chunk` enables.
    macro_rules! x86_path {
        ($(#[$doc:meta])* $name:ident, $vector:ty, $lanes:literal, $rows:literal, $features:literal,
         $splat:ident, $load:ident, $store:ident, $fma:ident) => {
            $(#[$doc])*
            #[derive(Clone, Copy)]
            pub(super) struct $name($vector);

            impl Lanes for $name {
                const LANES: usize = $lanes;
                #[inline(always)]
                unsafe fn splat(x: f32) -> Self {
                    $name(unsafe { $splat(x) })
                }
                #[inline(always)]
                unsafe fn load(p: *const f32) -> Self {
                    $name(unsafe { $load(p) })
                }
                #[inline(always)]
                unsafe fn store(self, p: *mut f32) {
                    unsafe { $store(p, self.0) }
                }
                #[inline(always)]
                unsafe fn fma(a: Self, b: Self, acc: Self) -> Self {
                    $name(unsafe { $fma(a.0, b.0, acc.0) })
                }
            }

            // SAFETY: `chunk` is only reached through `gemm_on`, which checks the features.
            unsafe impl Kernel for $name {
                const ROWS: usize = $rows;
                const COLS: usize = 2 * $lanes;
                #[target_feature(enable = $features)]
                unsafe fn chunk(
                    a: MatRef,
                    packed: &[f32],
                    k: usize,
                    n: usize,
                    rows: std::ops::Range<usize>,
                    out: &mut [f32],
                ) {
                    unsafe { tile_rows::<$name, $rows>(a, packed, k, n, rows, out) }
                }
            }
        };
    }

    x86_path!(
        /// AVX2 + FMA: 8 lanes, 6 × 16 tile (12 accumulators of 16 registers).
        Avx2, __m256, 8, 6, "avx2,fma", _mm256_set1_ps, _mm256_loadu_ps, _mm256_storeu_ps, _mm256_fmadd_ps
    );
    x86_path!(
        /// AVX-512F: 16 lanes, 8 × 32 tile (16 accumulators of 32 registers).
        Avx512, __m512, 16, 8, "avx512f", _mm512_set1_ps, _mm512_loadu_ps, _mm512_storeu_ps, _mm512_fmadd_ps
    );
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::*;

    fn data(len: usize, seed: u64) -> Vec<f32> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect()
    }

    /// Shapes around every tile edge, K across the K block and N across the N block, both operand
    /// layouts.
    #[test]
    fn every_path_equals_the_reference_bit_for_bit() {
        let shapes = [
            (1, 1, 1),
            (3, 5, 7),
            (6, 200, 16),
            (17, 300, 33),
            (13, 513, 70),
            (70, 27, 200),
            (5, 40, 600),
            (9, 0, 4),
        ];
        for (m, k, n) in shapes {
            let a = data(m * k, 1);
            let b = data(k * n, 2);
            for transposed in [false, true] {
                let (a_view, b_view) = if transposed {
                    (MatRef::new(&a, m, k, 1, m.max(1)), MatRef::new(&b, k, n, 1, k.max(1)))
                } else {
                    (MatRef::row_major(&a, m, k), MatRef::row_major(&b, k, n))
                };
                let mut expect = vec![f32::NAN; m * n];
                gemm_reference(a_view, b_view, &mut expect);
                for isa in isa::available() {
                    let mut got = vec![f32::NAN; m * n];
                    gemm_on(isa, a_view, b_view, &mut got);
                    let same = got.iter().zip(&expect).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{} differs at {m}x{k}x{n} (transposed {transposed})", isa.name());
                }
            }
        }
    }

    #[test]
    fn large_products_split_over_threads_give_the_same_bits() {
        let (m, k, n) = (300, 260, 50);
        let (a, b) = (data(m * k, 3), data(k * n, 4));
        let (a, b) = (MatRef::row_major(&a, m, k), MatRef::row_major(&b, k, n));
        let mut expect = vec![0.0; m * n];
        gemm_reference(a, b, &mut expect);
        let mut got = vec![0.0; m * n];
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        pool.install(|| gemm(a, b, &mut got));
        assert_eq!(
            got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            expect.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    #[should_panic(expected = "inner dimensions differ")]
    fn mismatched_shapes_are_refused() {
        let x = [0.0f32; 6];
        gemm(MatRef::row_major(&x, 2, 3), MatRef::row_major(&x, 2, 3), &mut [0.0; 9]);
    }
}
