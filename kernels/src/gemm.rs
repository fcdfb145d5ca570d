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
//! **The epilogue.** A dense layer's bias and ReLU ([`Epilogue`]) are applied to each output once
//! its chain is complete, while the output is still in cache: `out = relu(chain + bias[j])`, with
//! the same two roundings as the separate add and ReLU passes it replaces, so fusing changes no bit
//! (docs/determinism.md §Fused dense layers).
//!
//! **Layout.** Operands are strided views ([`MatRef`]) so transposes cost nothing. `b` is packed
//! into column panels of the path's tile width, zero-padded, so the inner loop reads it
//! contiguously whatever its strides: all of it before the chunks start, or, for short deep
//! products, one K block at a time by each chunk. Each register tile's rows of `a` are packed per K
//! block, step by step, so a transposed `a` (the weight gradients' `xᵀ·g`) is read as fast as a
//! plain one.

mod tile;

use std::mem::MaybeUninit;

use rayon::prelude::*;

use crate::isa::{self, Isa};

/// The K block: the tile accumulates this many steps in registers before storing its outputs.
pub const KC: usize = 256;

/// The N block, in output columns: the packed `KC × NC` part of `b` (256 KiB) stays in L2 while
/// every row tile of a chunk passes over it.
pub const NC: usize = 256;

/// Products with at least this many rows per thread are "tall": their rows are split into several
/// blocks per thread, and `b` is packed whole first (see `drive`). Every row block reads all of
/// `b`, so a deep product needs many rows per block for that to be cheap: at 128 rows per thread
/// the weight gradients' 200 rows over K = 16,384 counted as tall on one thread and ran at 66–69
/// GFLOP/s on an Ice Lake's AVX-512 path, against 108–116 as one short block.
const TALL_ROWS_PER_THREAD: usize = 512;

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

/// What is applied to each output after its chain: `out = relu?(chain + bias[j])`.
///
/// The bias add is one `f32` addition and the ReLU is burn's (`x` if `x > 0` or NaN, else `+0`),
/// so a fused product gives exactly the bits of the product followed by burn's add and ReLU.
#[derive(Debug, Clone, Copy, Default)]
pub struct Epilogue<'a> {
    /// One value per output column, added to every row.
    pub bias: Option<&'a [f32]>,
    /// Whether the ReLU follows (after the bias).
    pub relu: bool,
}

impl Epilogue<'_> {
    /// Nothing after the chain: a plain product.
    pub const NONE: Epilogue<'static> = Epilogue { bias: None, relu: false };

    /// The epilogue of the outputs from column `j0` on: the bias from its value `j0`.
    #[inline(always)]
    fn shifted(self, j0: usize) -> Self {
        Epilogue { bias: self.bias.map(|bias| &bias[j0..]), ..self }
    }

    /// Applies the epilogue to outputs `j0..j0 + row.len()` of one row.
    #[inline(always)]
    fn apply(&self, row: &mut [f32], j0: usize) {
        if let Some(bias) = self.bias {
            row.iter_mut().zip(&bias[j0..]).for_each(|(y, b)| *y += b);
        }
        if self.relu {
            row.iter_mut().for_each(|y| *y = relu(*y));
        }
    }
}

/// burn-flex's ReLU, bit for bit: NaN propagates, everything not above zero becomes `+0`.
#[inline(always)]
pub fn relu(x: f32) -> f32 {
    if x.is_nan() || x > 0.0 { x } else { 0.0 }
}

/// `out = a · b`, row-major `[a.rows, b.cols]`, on the [`isa::active`] path.
pub fn gemm(a: MatRef, b: MatRef, out: &mut [f32]) {
    gemm_on(isa::active(), a, b, out);
}

/// `out = a · b` on the given path (panics if the CPU cannot run it). Every path gives the same bits.
pub fn gemm_on(isa: Isa, a: MatRef, b: MatRef, out: &mut [f32]) {
    // SAFETY: every `f32` is a valid `MaybeUninit<f32>`, and only `f32`s are written back.
    let out = unsafe { &mut *(out as *mut [f32] as *mut [MaybeUninit<f32>]) };
    product_into(isa, a, b, Epilogue::NONE, out);
}

/// `epilogue(a · b)` in a new row-major `[a.rows, b.cols]` buffer, on the [`isa::active`] path.
/// The buffer is not zero-filled first: the kernel writes every element.
pub fn product(a: MatRef, b: MatRef, epilogue: Epilogue) -> Vec<f32> {
    product_on(isa::active(), a, b, epilogue)
}

/// [`product`] on the given path (panics if the CPU cannot run it).
pub fn product_on(isa: Isa, a: MatRef, b: MatRef, epilogue: Epilogue) -> Vec<f32> {
    let len = a.rows * b.cols;
    let mut out = Vec::with_capacity(len);
    product_into(isa, a, b, epilogue, &mut out.spare_capacity_mut()[..len]);
    // SAFETY: `product_into` initialised all `len` elements.
    unsafe { out.set_len(len) };
    out
}

/// Writes every element of `out` with `epilogue(a · b)`.
fn product_into(isa: Isa, a: MatRef, b: MatRef, epilogue: Epilogue, out: &mut [MaybeUninit<f32>]) {
    assert_eq!(a.cols, b.rows, "inner dimensions differ: {}x{} · {}x{}", a.rows, a.cols, b.rows, b.cols);
    assert_eq!(
        out.len(),
        a.rows * b.cols,
        "output of {}x{} needs {} elements",
        a.rows,
        b.cols,
        a.rows * b.cols
    );
    if let Some(bias) = epilogue.bias {
        assert_eq!(bias.len(), b.cols, "a bias of {} for {} output columns", bias.len(), b.cols);
    }
    assert!(isa.is_available(), "kernel path {} is not available on this CPU", isa.name());
    if out.is_empty() {
        return;
    }
    match isa {
        Isa::Portable => drive::<tile::Portable>(a, b, epilogue, out),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => drive::<tile::x86::Avx2>(a, b, epilogue, out),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => drive::<tile::x86::Avx512>(a, b, epilogue, out),
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx2 | Isa::Avx512 => unreachable!("not available off x86-64"),
    }
}

/// The reference: the contract written as three loops, then the epilogue (tests compare every path
/// against it).
pub fn gemm_reference(a: MatRef, b: MatRef, epilogue: Epilogue, out: &mut [f32]) {
    for i in 0..a.rows {
        for j in 0..b.cols {
            out[i * b.cols + j] = (0..a.cols).fold(0.0f32, |acc, k| a.at(i, k).mul_add(b.at(k, j), acc));
        }
        epilogue.apply(&mut out[i * b.cols..(i + 1) * b.cols], 0);
    }
}

/// Sixteen `f32`s on a 64-byte boundary: the storage of a packed `b`, so that every vector load of
/// a panel row is aligned. A 64-byte AVX-512 load that straddles two cache lines costs two loads.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([f32; 16]);

/// The `f32`s of `lines`, in order.
fn line_floats(lines: &[Line]) -> &[f32] {
    // SAFETY: a `Line` is 16 `f32`s with no padding (`repr(C)`, 64 bytes).
    unsafe { std::slice::from_raw_parts(lines.as_ptr().cast(), lines.len() * 16) }
}

/// Packs `b` (`K × N`) for tiles `cols` wide: K block by K block (each `kc × ⌈N / cols⌉·cols`,
/// contiguous, by [`pack_block`]). A K block's panels are adjacent, so the block stays in L2 while
/// every row tile passes over it; panel-major order would put them a whole panel (`K·cols` floats)
/// apart, and with deep K those addresses collide in the same cache sets. Every element, padding
/// included, is written once: no zero fill first (for the weight gradients' `b`, 16,384 × 200, the
/// fill cost as much as a tenth of the product). The result is 64-byte aligned, and so is every
/// panel row (`cols` is 16 or 64).
fn pack(b: MatRef, cols: usize) -> Vec<Line> {
    let block_len = KC * b.cols.div_ceil(cols) * cols;
    let len = b.rows * b.cols.div_ceil(cols) * cols;
    let mut packed: Vec<Line> = Vec::with_capacity(len / 16);
    // SAFETY: the capacity holds `len / 16` lines of 16 `f32`s each (`len` is a multiple of `cols`).
    let slots: &mut [MaybeUninit<f32>] =
        unsafe { std::slice::from_raw_parts_mut(packed.as_mut_ptr().cast(), len) };
    slots.par_chunks_mut(block_len).enumerate().for_each(|(kb, block)| pack_block(b, cols, kb * KC, block));
    // SAFETY: the loop above wrote all `len` elements, i.e. `len / 16` whole lines.
    unsafe { packed.set_len(len / 16) };
    packed
}

/// Packs the K block of `b` from step `k0` into `block` for tiles `cols` wide: `kc × ⌈N / cols⌉·cols`
/// floats, `kc` being `block.len()` over that width, panel by panel, each `kc × cols` row-major and
/// zero-padded. Every element is written. Inlined, so that a chunk that packs its own blocks copies
/// with its path's vectors.
#[inline(always)]
fn pack_block(b: MatRef, cols: usize, k0: usize, block: &mut [MaybeUninit<f32>]) {
    // The widths of the paths' tiles, as constants so that copying a full row is inlined.
    match cols {
        16 => pack_block_for::<16>(b, k0, block),
        64 => pack_block_for::<64>(b, k0, block),
        _ => unreachable!("no path has tiles {cols} wide"),
    }
}

/// [`pack_block`] for `COLS`-wide panels.
#[inline(always)]
fn pack_block_for<const COLS: usize>(b: MatRef, k0: usize, block: &mut [MaybeUninit<f32>]) {
    let panels = b.cols.div_ceil(COLS);
    let kc = block.len() / (panels * COLS);
    for (p, panel) in block.chunks_exact_mut(kc * COLS).enumerate() {
        let (j0, width) = (p * COLS, COLS.min(b.cols - p * COLS));
        for (s, row) in panel.chunks_exact_mut(COLS).enumerate() {
            let start = (k0 + s) * b.row_stride + j0 * b.col_stride;
            if b.col_stride == 1 && width == COLS {
                let src = &b.data[start..start + COLS];
                // SAFETY: `src` and `row` are `COLS` floats each and do not overlap (`row` is the
                // packing's own buffer). A copy of constant length is inlined as vector moves.
                unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), row.as_mut_ptr().cast(), COLS) };
            } else if b.col_stride == 1 {
                row[..width].iter_mut().zip(&b.data[start..start + width]).for_each(|(slot, x)| {
                    slot.write(*x);
                });
                row[width..].iter_mut().for_each(|slot| {
                    slot.write(0.0);
                });
            } else {
                row.iter_mut().enumerate().for_each(|(j, slot)| {
                    slot.write(if j < width { b.data[start + j * b.col_stride] } else { 0.0 });
                });
            }
        }
    }
}

/// Packs `b` (whole, or per K block in each chunk), then computes row blocks of the output on the
/// rayon pool (rows only: each output's chain is computed whole by one thread).
fn drive<K: tile::Kernel>(a: MatRef, b: MatRef, epilogue: Epilogue, out: &mut [MaybeUninit<f32>]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    if k == 0 {
        for row in out.chunks_exact_mut(n) {
            row.iter_mut().for_each(|x| {
                x.write(0.0);
            });
            // SAFETY: every element of `row` was just written.
            epilogue.apply(unsafe { &mut *(row as *mut [MaybeUninit<f32>] as *mut [f32]) }, 0);
        }
        return;
    }
    let (tiles, threads) = (m.div_ceil(K::ROWS), rayon::current_num_threads());
    let tall = m >= TALL_ROWS_PER_THREAD * threads;
    // Short and deep (the weight gradients' 200 rows over K = 16,384): each thread packs one K
    // block of `b` at a time into its own buffer, just before its tiles use it, instead of all of
    // `b` being packed first. Packed whole, `b` (16 MiB there) goes out to memory and every thread
    // reads all of it back; packed per block, it is read where `g` lies and used from L2. Every
    // thread packs the whole width of each block, so a short product packs `b` once per thread,
    // which still costs less than the round trip: on 2 threads of an Ice Lake that product went
    // from 150–159 to 201–215 GFLOP/s (docs/determinism.md §Matrix products). Tall products reuse
    // each packed block over many rows and keep packing first.
    // One register tile of rows (a policy's forward pass on one observation) uses each element of
    // `b` once, so a row-major `b` is read in place rather than copied first.
    let in_place = m <= K::ROWS && b.col_stride == 1;
    let per_block = !tall && k > KC;
    let lines = if in_place || per_block { Vec::new() } else { pack(b, K::COLS) };
    let packed = if in_place {
        tile::PackedB::InPlace(b)
    } else if per_block {
        tile::PackedB::PerBlock(b)
    } else {
        tile::PackedB::Whole(line_floats(&lines))
    };
    // Row blocks of whole tiles: about four per thread for tall products, so each block reuses the
    // packed `b` over many rows and the pool can balance them; one per thread for short ones (the
    // weight gradients' 200 rows over K = 16,384), so each K block of `b` is read once per thread,
    // not once per block (measured: median 112 GFLOP/s against 93 with one tile per block, 8
    // interleaved runs). "Tall" counts rows, not tiles, so that it does not depend on the path's
    // tile height: in 6-row tiles those 200 rows are 34 tiles, which counted as tall, and the 8
    // blocks it then made took that product to 68 GFLOP/s on 2 threads of the AVX2 path, against
    // 106 with one block per thread (medians of 4 interleaved runs on an Ice Lake). The split
    // cannot change a result: each output is computed by one thread.
    let blocks = if tall { 4 * threads } else { threads.min(tiles) };
    let block = tiles.div_ceil(blocks) * K::ROWS;
    let run = |(index, rows): (usize, &mut [MaybeUninit<f32>])| {
        let start = index * block;
        let range = start..start + rows.len() / n;
        let chunk = tile::Chunk { a, packed, k, n, rows: range, out: rows.as_mut_ptr().cast(), epilogue };
        // SAFETY: `product_into` checked that the CPU runs this path; a whole `packed` was packed for it;
        // `rows` holds exactly the output rows `range`.
        unsafe { K::chunk(&chunk) }
    };
    if m * n * k < PARALLEL_WORK {
        out.chunks_mut(block * n).enumerate().for_each(run);
    } else {
        out.par_chunks_mut(block * n).enumerate().for_each(run);
    }
}

#[cfg(test)]
mod tests;
