//! The register tiles of every kernel path (docs/determinism.md §Matrix products): one generic body,
//! [`tile_rows`], instantiated with each path's SIMD vector.

use super::{Epilogue, KC, MatRef, NC};

/// The most rows any path's register tile has.
const MAX_ROWS: usize = 8;

/// One kernel path: a register tile of `ROWS` output rows × `2·LANES` output columns.
///
/// # Safety
/// `chunk` may only be called where the path [`crate::isa::Isa::is_available`].
pub(super) unsafe trait Kernel {
    /// Output rows per register tile.
    const ROWS: usize;
    /// Output columns per register tile.
    const COLS: usize;

    /// Computes one [`Chunk`] of the output.
    ///
    /// # Safety
    /// The CPU must support the path; `chunk.packed` must be `b` packed for `Self::COLS`;
    /// `chunk.out` must be valid for writes of `chunk.rows.len() · chunk.n` elements.
    unsafe fn chunk(chunk: &Chunk);
}

/// A run of output rows for one thread: the operands, the rows and where they go.
pub(super) struct Chunk<'a> {
    /// The left operand, whole.
    pub(super) a: MatRef<'a>,
    /// The right operand, packed by `pack` for the path's tile width.
    pub(super) packed: &'a [f32],
    /// The inner dimension.
    pub(super) k: usize,
    /// Output columns.
    pub(super) n: usize,
    /// The output rows this chunk computes.
    pub(super) rows: std::ops::Range<usize>,
    /// The first of those rows in the output, row-major with `n` columns.
    pub(super) out: *mut f32,
    /// What follows each output's chain.
    pub(super) epilogue: Epilogue<'a>,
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
    /// `a + b`, per lane.
    /// # Safety
    /// The path's CPU features are present.
    unsafe fn add(a: Self, b: Self) -> Self;
    /// [`super::relu`], per lane: `x` where `x > 0` or NaN, else `+0`.
    /// # Safety
    /// The path's CPU features are present.
    unsafe fn relu(x: Self) -> Self;
}

/// Copies the `live` rows `r0..r0 + live` of a strided `a`'s columns `k0..k0 + kc` into `dst`,
/// step-major (`dst[s·ROWS + r] = a[r0 + r][k0 + s]`), zeros for the rows of the tile past `live`.
/// Packing per tile keeps these strided reads interleaved with the tile's arithmetic. Two
/// alternatives were measured slower on the `xᵀ·g` of 16,384 rows: packing all of `a` up front
/// (76 against 88 GFLOP/s, means of three interleaved runs) and packing 16 tiles at a time, each of
/// `x`'s rows read once per K block (57 against 98, two interleaved runs).
#[inline(always)]
fn pack_a<const ROWS: usize>(a: MatRef, r0: usize, live: usize, k0: usize, kc: usize, dst: &mut [f32]) {
    let dst = &mut dst[..kc * ROWS];
    if live < ROWS {
        dst.fill(0.0);
    }
    for (s, step) in dst.chunks_exact_mut(ROWS).enumerate() {
        let start = (k0 + s) * a.col_stride + r0 * a.row_stride;
        if a.row_stride == 1 && live == ROWS {
            // Constant length: inlined, not a call to memmove.
            step.copy_from_slice(&a.data[start..start + ROWS]);
        } else {
            step[..live].iter_mut().enumerate().for_each(|(r, x)| *x = a.data[start + r * a.row_stride]);
        }
    }
}

/// The body every path shares: for each K block, each N block and each `ROWS`-row tile, find the
/// tile's rows of `a` (in place when each row is contiguous, else packed step by step); then
/// for each column panel of the N block, load the tile's outputs (start from zero in the first K
/// block), run the FMA chain over the K block, apply the epilogue in registers after the last K
/// block, and store them. Full-width panels move straight between registers and `out`; the last,
/// narrower panel goes through a small buffer.
///
/// # Safety
/// `V`'s CPU features are present (the caller is compiled with them so this inlines into SIMD);
/// `chunk.out` is valid for writes of `chunk.rows.len() · chunk.n` elements; `chunk.packed` is `b`
/// packed by `pack` for `2·V::LANES` columns.
#[inline(always)]
unsafe fn tile_rows<V: Lanes, const ROWS: usize>(chunk: &Chunk) {
    let Chunk { a, packed, k, n, ref rows, out, epilogue } = *chunk;
    let lanes = V::LANES;
    let cols = 2 * lanes;
    debug_assert!(cols <= 32 && ROWS <= MAX_ROWS);
    let panel_count = n.div_ceil(cols);
    let mut a_pack = [0.0f32; MAX_ROWS * KC];
    let mut edge = [[0.0f32; 32]; ROWS];
    for k0 in (0..k).step_by(KC) {
        let kc = KC.min(k - k0);
        let (first, last) = (k0 == 0, k0 + kc == k);
        for p0 in (0..panel_count).step_by(NC / cols) {
            for r0 in (rows.start..rows.end).step_by(ROWS) {
                let live = ROWS.min(rows.end - r0);
                // Row `r` of the tile reads `a_rows[r][step · a_step]`; rows past `live` repeat the
                // last live row (in place) or read the packing's zeros: computed, never stored.
                let (a_rows, a_step): ([*const f32; ROWS], usize) = if a.col_stride == 1 {
                    let row = |r: usize| {
                        let i = r0 + r.min(live - 1);
                        // SAFETY: row `i` of `a` exists and has at least `k0 + kc` columns.
                        unsafe { a.data.as_ptr().add(i * a.row_stride + k0) }
                    };
                    (std::array::from_fn(row), 1)
                } else {
                    pack_a::<ROWS>(a, r0, live, k0, kc, &mut a_pack);
                    // SAFETY: `a_pack` holds `MAX_ROWS · KC ≥ ROWS · kc` elements.
                    (std::array::from_fn(|r| unsafe { a_pack.as_ptr().add(r) }), ROWS)
                };
                for p in p0..panel_count.min(p0 + NC / cols) {
                    let (j0, width) = (p * cols, cols.min(n - p * cols));
                    let full = width == cols;
                    // SAFETY (this block): rows `r < live` of the tile lie in `out`'s rows, columns
                    // `j0..j0 + width` in its `n`; `panel` holds `kc` steps of `cols` from `k0`.
                    unsafe {
                        let row_out = |r: usize| out.add((r0 - rows.start + r) * n + j0);
                        let zero = V::splat(0.0);
                        let mut acc = [[zero; 2]; ROWS];
                        if !first {
                            for (r, pair) in acc.iter_mut().enumerate() {
                                if r < live {
                                    let src = if full {
                                        row_out(r).cast_const()
                                    } else {
                                        std::ptr::copy_nonoverlapping(
                                            row_out(r),
                                            edge[r].as_mut_ptr(),
                                            width,
                                        );
                                        edge[r].as_ptr()
                                    };
                                    *pair = [V::load(src), V::load(src.add(lanes))];
                                }
                            }
                        }
                        let panel = packed.as_ptr().add(k0 * panel_count * cols + p * kc * cols);
                        for step in 0..kc {
                            let b0 = V::load(panel.add(step * cols));
                            let b1 = V::load(panel.add(step * cols + lanes));
                            for (r, pair) in acc.iter_mut().enumerate() {
                                let x = V::splat(*a_rows[r].add(step * a_step));
                                pair[0] = V::fma(x, b0, pair[0]);
                                pair[1] = V::fma(x, b1, pair[1]);
                            }
                        }
                        if last {
                            if let Some(bias) = epilogue.bias {
                                let mut padded = [0.0f32; 32];
                                padded[..width].copy_from_slice(&bias[j0..j0 + width]);
                                let bias = [V::load(padded.as_ptr()), V::load(padded.as_ptr().add(lanes))];
                                for pair in acc.iter_mut() {
                                    *pair = [V::add(pair[0], bias[0]), V::add(pair[1], bias[1])];
                                }
                            }
                            if epilogue.relu {
                                for pair in acc.iter_mut() {
                                    *pair = [V::relu(pair[0]), V::relu(pair[1])];
                                }
                            }
                        }
                        for (r, pair) in acc.iter().enumerate() {
                            if r < live {
                                let dst = row_out(r);
                                if full {
                                    pair[0].store(dst);
                                    pair[1].store(dst.add(lanes));
                                } else {
                                    pair[0].store(edge[r].as_mut_ptr());
                                    pair[1].store(edge[r].as_mut_ptr().add(lanes));
                                    std::ptr::copy_nonoverlapping(edge[r].as_ptr(), dst, width);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Eight plain `f32` lanes with `f32::mul_add`: the path every target has (on aarch64 LLVM turns
/// it into NEON FMAs; on x86-64 without FMA `mul_add` is a correctly rounded library call).
#[derive(Clone, Copy)]
pub(super) struct Portable([f32; 8]);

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
    #[inline(always)]
    unsafe fn add(a: Self, b: Self) -> Self {
        Portable(std::array::from_fn(|l| a.0[l] + b.0[l]))
    }
    #[inline(always)]
    unsafe fn relu(x: Self) -> Self {
        Portable(x.0.map(super::relu))
    }
}

// SAFETY: plain Rust, valid on every CPU.
unsafe impl Kernel for Portable {
    const ROWS: usize = 4;
    const COLS: usize = 16;
    unsafe fn chunk(chunk: &Chunk) {
        unsafe { tile_rows::<Portable, 4>(chunk) }
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) mod x86 {
    use std::arch::x86_64::*;

    use super::{Chunk, Kernel, Lanes, tile_rows};

    /// One x86 path: its vector type and intrinsics, its tile and the features `chunk` enables.
    macro_rules! x86_path {
        ($(#[$doc:meta])* $name:ident, $vector:ty, $lanes:literal, $rows:literal, $features:literal,
         $splat:ident, $load:ident, $store:ident, $fma:ident, $add:ident, $relu:ident) => {
            $(#[$doc])*
            #[derive(Clone, Copy)]
            pub(in crate::gemm) struct $name($vector);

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
                #[inline(always)]
                unsafe fn add(a: Self, b: Self) -> Self {
                    $name(unsafe { $add(a.0, b.0) })
                }
                #[inline(always)]
                unsafe fn relu(x: Self) -> Self {
                    $name(unsafe { $relu(x.0) })
                }
            }

            // SAFETY: `chunk` is only reached through `product_into`, which checks the features.
            unsafe impl Kernel for $name {
                const ROWS: usize = $rows;
                const COLS: usize = 2 * $lanes;
                #[target_feature(enable = $features)]
                unsafe fn chunk(chunk: &Chunk) {
                    unsafe { tile_rows::<$name, $rows>(chunk) }
                }
            }
        };
    }

    /// burn's ReLU on 8 lanes: keep the lanes that are not `≤ 0` (above zero or NaN), zero the rest.
    #[inline(always)]
    unsafe fn relu_avx2(x: __m256) -> __m256 {
        unsafe { _mm256_and_ps(_mm256_cmp_ps::<_CMP_NLE_UQ>(x, _mm256_setzero_ps()), x) }
    }

    /// burn's ReLU on 16 lanes, as [`relu_avx2`].
    #[inline(always)]
    unsafe fn relu_avx512(x: __m512) -> __m512 {
        unsafe { _mm512_maskz_mov_ps(_mm512_cmp_ps_mask::<_CMP_NLE_UQ>(x, _mm512_setzero_ps()), x) }
    }

    x86_path!(
        /// AVX2 + FMA: 8 lanes, 6 × 16 tile (12 accumulators of 16 registers).
        Avx2, __m256, 8, 6, "avx2,fma", _mm256_set1_ps, _mm256_loadu_ps, _mm256_storeu_ps, _mm256_fmadd_ps,
        _mm256_add_ps, relu_avx2
    );
    x86_path!(
        /// AVX-512F: 16 lanes, 8 × 32 tile (16 accumulators of 32 registers).
        Avx512, __m512, 16, 8, "avx512f", _mm512_set1_ps, _mm512_loadu_ps, _mm512_storeu_ps, _mm512_fmadd_ps,
        _mm512_add_ps, relu_avx512
    );
}
