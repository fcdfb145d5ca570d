//! The register tiles of every kernel path (docs/determinism.md §Matrix products): one generic body,
//! [`tile_rows`], instantiated with each path's SIMD vector.

use super::{Epilogue, KC, Line, MatRef, NC, pack_block};

/// The most rows any path's register tile has.
const MAX_ROWS: usize = 8;

/// The most columns any path's register tile has (AVX-512: four vectors of 16).
const MAX_COLS: usize = 64;

/// One kernel path: a register tile of `ROWS` output rows × `COLS` output columns (a whole number
/// of SIMD vectors per row).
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
    /// The right operand: packed by `pack` for the path's tile width, to be packed K block by K
    /// block, or to be read in place.
    pub(super) packed: PackedB<'a>,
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

/// The right operand of a chunk: packed whole before the chunks start, packed by the chunk itself
/// one K block at a time into its own buffer, or read in place (`drive` chooses).
#[derive(Clone, Copy)]
pub(super) enum PackedB<'a> {
    /// `b` packed by `pack` for the path's tile width, every K block.
    Whole(&'a [f32]),
    /// `b` itself, for `pack_block` to pack each K block as the chunk reaches it.
    PerBlock(MatRef<'a>),
    /// `b` itself, row-major (column stride 1), read in place: each full panel's steps straight
    /// from `b`'s rows, only the last, narrower panel packed (a vector load past its width would
    /// read past the end of `b`). For products of one register tile, which use each element of
    /// `b` once, so that packing it is pure cost.
    InPlace(MatRef<'a>),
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
            prefetch(a.data, start + KC * a.col_stride);
            // Constant length: inlined, not a call to memmove.
            step.copy_from_slice(&a.data[start..start + ROWS]);
        } else {
            step[..live].iter_mut().enumerate().for_each(|(r, x)| *x = a.data[start + r * a.row_stride]);
        }
    }
}

/// Asks for the cache line of `data[index]` to be brought into L2, if `index` lies in `data`; on
/// other targets than x86-64, nothing. [`pack_a`] uses it for the same tile's step in the next K
/// block: a transposed `a` is read one line per step (the weight gradients' `x` rows are 800 bytes
/// apart), and without it each of those lines is a miss the packing waits for.
#[inline(always)]
fn prefetch(data: &[f32], index: usize) {
    #[cfg(target_arch = "x86_64")]
    if index < data.len() {
        use std::arch::x86_64::{_MM_HINT_T1, _mm_prefetch};
        // SAFETY: a prefetch reads nothing and cannot fault; the address lies inside `data`.
        unsafe { _mm_prefetch::<_MM_HINT_T1>(data.as_ptr().add(index).cast()) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (data, index);
}

/// The body every path shares: for each K block, each N block and each `ROWS`-row tile, find the
/// tile's rows of `a` (in place when each row is contiguous, else packed step by step), then run
/// [`panel`] on each column panel of the N block, on as many of its `VECS` vectors per row as the
/// panel's width needs (the last panel of 200 columns on AVX-512 is 8 wide: one vector, not four).
///
/// # Safety
/// `V`'s CPU features are present (the caller is compiled with them so this inlines into SIMD);
/// `chunk.out` is valid for writes of `chunk.rows.len() · chunk.n` elements; a whole
/// `chunk.packed` is `b` packed by `pack` for `VECS·V::LANES` columns, an in-place one has column
/// stride 1.
#[inline(always)]
unsafe fn tile_rows<V: Lanes, const ROWS: usize, const VECS: usize>(chunk: &Chunk) {
    let Chunk { a, packed, k, n, ref rows, out, epilogue } = *chunk;
    let (lanes, cols) = (V::LANES, VECS * V::LANES);
    debug_assert!(cols <= MAX_COLS && ROWS <= MAX_ROWS && (1..=4).contains(&VECS));
    let panel_count = n.div_ceil(cols);
    let mut a_pack = [0.0f32; MAX_ROWS * KC];
    let mut edge = [[0.0f32; MAX_COLS]; ROWS];
    let block_len = KC * panel_count * cols;
    let mut own_block: Vec<Line> = match packed {
        PackedB::Whole(_) => Vec::new(),
        PackedB::PerBlock(_) => Vec::with_capacity(block_len / 16),
        PackedB::InPlace(_) => Vec::with_capacity(KC * cols / 16),
    };
    // Packs `floats` floats of `b`'s K block from `k0` into `own_block` (see `pack_block`).
    let mut pack_own = |b: MatRef, k0: usize, floats: usize| -> *const f32 {
        // SAFETY: `own_block`'s capacity holds every block packed into it (at most `block_len`
        // floats, or `KC · cols` for one panel); `pack_block` writes all `floats`.
        let slots = unsafe { std::slice::from_raw_parts_mut(own_block.as_mut_ptr().cast(), floats) };
        pack_block(b, cols, k0, slots);
        own_block.as_ptr().cast()
    };
    for k0 in (0..k).step_by(KC) {
        let kc = KC.min(k - k0);
        let base: *const f32 = match packed {
            // SAFETY: the packed `b` holds every K block, `panel_count · cols` floats per step.
            PackedB::Whole(whole) => unsafe { whole.as_ptr().add(k0 * panel_count * cols) },
            PackedB::PerBlock(b) => pack_own(b, k0, kc * panel_count * cols),
            PackedB::InPlace(_) => std::ptr::null(),
        };
        let steps = Steps { kc, first: k0 == 0, last: k0 + kc == k };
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
                    let (b, b_step) = match packed {
                        // SAFETY: a full panel's columns `j0..j0 + cols` lie in `b`'s `n`.
                        PackedB::InPlace(b) if width == cols => {
                            (unsafe { b.data.as_ptr().add(k0 * b.row_stride + j0) }, b.row_stride)
                        }
                        PackedB::InPlace(b) => {
                            let last = MatRef { data: &b.data[j0..], cols: width, ..b };
                            (pack_own(last, k0, kc * cols), cols)
                        }
                        // SAFETY: the packed block holds `kc` steps of `cols` floats per panel.
                        _ => (unsafe { base.add(p * kc * cols) }, cols),
                    };
                    let tile = Tile {
                        a_rows,
                        a_step,
                        b,
                        b_step,
                        // SAFETY: row `r0` lies in the chunk's rows, column `j0` in its `n`.
                        out: unsafe { out.add((r0 - rows.start) * n + j0) },
                        out_step: n,
                        live,
                        width,
                    };
                    let epilogue = epilogue.shifted(j0);
                    // SAFETY: as this function's; the tile's rows and columns lie in `out`, and
                    // each arm's vectors cover `width` (`VECS` bounds the arms that can run).
                    unsafe {
                        match width.div_ceil(lanes) {
                            1 => panel::<V, ROWS, 1>(&tile, steps, epilogue, &mut edge),
                            2 => panel::<V, ROWS, 2>(&tile, steps, epilogue, &mut edge),
                            3 if VECS >= 3 => panel::<V, ROWS, 3>(&tile, steps, epilogue, &mut edge),
                            4 if VECS >= 4 => panel::<V, ROWS, 4>(&tile, steps, epilogue, &mut edge),
                            _ => unreachable!("a panel wider than the path's tile"),
                        }
                    }
                }
            }
        }
    }
}

/// [`tile_rows`] with `ROWS`-row tiles, or with 1-row tiles for a chunk of one row (a forward
/// pass on one observation), so that a full tile's other rows, computed and never stored, cost no
/// FMAs: such a product streams `b` once and is bound by its loads, not its arithmetic. Every
/// output's chain is the same either way.
///
/// # Safety
/// As [`tile_rows`]'s.
#[inline(always)]
unsafe fn tile_chunk<V: Lanes, const ROWS: usize, const VECS: usize>(chunk: &Chunk) {
    // SAFETY: as this function's.
    unsafe {
        if chunk.rows.len() == 1 { tile_rows::<V, 1, VECS>(chunk) } else { tile_rows::<V, ROWS, VECS>(chunk) }
    }
}

/// One K block's steps: how many, and whether the block is the first (the chain starts from zero)
/// and the last (the epilogue follows).
#[derive(Clone, Copy)]
struct Steps {
    kc: usize,
    first: bool,
    last: bool,
}

/// One register tile's operands over a K block: `ROWS` rows of `a` (row `r`'s step `s` at
/// `a_rows[r] + s·a_step`), the packed panel of `b` (step `s` at `b + s·b_step`), and the tile's
/// outputs (row `r` at `out + r·out_step`, `width` columns, of which only the first `live` rows
/// are stored).
struct Tile<const ROWS: usize> {
    a_rows: [*const f32; ROWS],
    a_step: usize,
    b: *const f32,
    b_step: usize,
    out: *mut f32,
    out_step: usize,
    live: usize,
    width: usize,
}

/// Runs one tile's FMA chains over one K block on `VECS` vectors per row: load the outputs (start
/// from zero in the first K block), chain over the block's steps, apply the epilogue in registers
/// after the last K block, and store them. A tile as wide as its vectors moves straight between
/// registers and `out`; a narrower one goes through `edge` (the caller's, so that it is not
/// zeroed for every tile: with K = 5 that doubled the time of the input layer's product).
///
/// # Safety
/// `V`'s CPU features are present; `tile` names readable operands and writable outputs as
/// [`Tile`] describes; `width ≤ VECS·LANES ≤ MAX_COLS`; `epilogue`'s bias, if any, has at least
/// `width` values.
#[inline(always)]
unsafe fn panel<V: Lanes, const ROWS: usize, const VECS: usize>(
    tile: &Tile<ROWS>,
    steps: Steps,
    epilogue: Epilogue,
    edge: &mut [[f32; MAX_COLS]; ROWS],
) {
    let lanes = V::LANES;
    let Tile { a_rows, a_step, b, b_step, out, out_step, live, width } = *tile;
    let full = width == VECS * lanes;
    // SAFETY (this block): as the function's.
    unsafe {
        let row_out = |r: usize| out.add(r * out_step);
        let mut acc = [[V::splat(0.0); VECS]; ROWS];
        if !steps.first {
            for (r, vectors) in acc.iter_mut().enumerate().take(live) {
                let src = if full {
                    row_out(r).cast_const()
                } else {
                    std::ptr::copy_nonoverlapping(row_out(r), edge[r].as_mut_ptr(), width);
                    edge[r].as_ptr()
                };
                *vectors = std::array::from_fn(|v| V::load(src.add(v * lanes)));
            }
        }
        for step in 0..steps.kc {
            let bs: [V; VECS] = std::array::from_fn(|v| V::load(b.add(step * b_step + v * lanes)));
            for (r, vectors) in acc.iter_mut().enumerate() {
                let x = V::splat(*a_rows[r].add(step * a_step));
                for (y, bv) in vectors.iter_mut().zip(&bs) {
                    *y = V::fma(x, *bv, *y);
                }
            }
        }
        if steps.last {
            if let Some(bias) = epilogue.bias {
                let mut padded = [0.0f32; MAX_COLS];
                padded[..width].copy_from_slice(&bias[..width]);
                let bias: [V; VECS] = std::array::from_fn(|v| V::load(padded.as_ptr().add(v * lanes)));
                for vectors in acc.iter_mut() {
                    for (y, bv) in vectors.iter_mut().zip(&bias) {
                        *y = V::add(*y, *bv);
                    }
                }
            }
            if epilogue.relu {
                acc.iter_mut().flatten().for_each(|y| *y = V::relu(*y));
            }
        }
        for (r, vectors) in acc.iter().enumerate().take(live) {
            let dst = if full { row_out(r) } else { edge[r].as_mut_ptr() };
            for (v, y) in vectors.iter().enumerate() {
                y.store(dst.add(v * lanes));
            }
            if !full {
                std::ptr::copy_nonoverlapping(edge[r].as_ptr(), row_out(r), width);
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
        unsafe { tile_chunk::<Portable, 4, 2>(chunk) }
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) mod x86 {
    use std::arch::x86_64::*;

    use super::{Chunk, Kernel, Lanes, tile_chunk};

    /// One x86 path: its vector type and intrinsics, its tile and the features `chunk` enables.
    macro_rules! x86_path {
        ($(#[$doc:meta])* $name:ident, $vector:ty, $lanes:literal, $rows:literal, $vecs:literal, $features:literal,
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
                const COLS: usize = $vecs * $lanes;
                #[target_feature(enable = $features)]
                unsafe fn chunk(chunk: &Chunk) {
                    unsafe { tile_chunk::<$name, $rows, $vecs>(chunk) }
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
        Avx2, __m256, 8, 6, 2, "avx2,fma", _mm256_set1_ps, _mm256_loadu_ps, _mm256_storeu_ps, _mm256_fmadd_ps,
        _mm256_add_ps, relu_avx2
    );
    x86_path!(
        /// AVX-512F: 16 lanes, 6 × 64 tile (24 accumulators of 32 registers). Four vectors per row
        /// and six rows, rather than two and eight: fewer broadcast streams from `a` per FMA.
        /// Measured on one Ice Lake thread, same loop in C: 16,384 × 200 @ 200 × 192 at 139–145
        /// GFLOP/s against 122–125, 4,096 × 256 @ 256 × 256 at 149–155 against 84–133.
        Avx512, __m512, 16, 6, 4, "avx512f", _mm512_set1_ps, _mm512_loadu_ps, _mm512_storeu_ps, _mm512_fmadd_ps,
        _mm512_add_ps, relu_avx512
    );
}
