//! Cortex-M4F / M7 fast path: the DSP extension's dual 16-bit multiply-accumulate
//! (`SXTB16` + `SMLAD`: four exact byte products per two instructions), FPv4 `VFMA` for the
//! lanes and `VCVTB` for the f16 scales, in stable inline assembly.
//!
//! It implements the reference accumulation order exactly (same lanes, same integer sums,
//! fused multiply-add, same final sum), so its results equal the reference bit for bit. The
//! eight lanes live in `s16`-`s23` for the whole row.

#![allow(unsafe_code)]

use super::reference::{hsum, LANES};
use core::arch::asm;

/// Zeroes the lane registers s16-s23 (VFP has no immediate 0.0).
macro_rules! zero_lanes {
    () => {
        "mov {t0}, #0\n vmov s16, {t0}\n vmov s17, {t0}\n vmov s18, {t0}\n vmov s19, {t0}\n vmov s20, {t0}\n vmov s21, {t0}\n vmov s22, {t0}\n vmov s23, {t0}"
    };
}

/// Loads the block scale product `d_w x d_x` into s0.
macro_rules! block_scale {
    () => {
        "ldrh {t0}, [{w}]\n ldrh {t1}, [{x}]\n vmov s0, {t0}\n vcvtb.f32.f16 s0, s0\n vmov s1, {t1}\n vcvtb.f32.f16 s1, s1\n vmul.f32 s0, s0, s1"
    };
}

/// Converts lane `$lane`'s exact integer sum ({t4}) to f32 and fuses it with the block
/// scale: lane += s0 x sum (`VFMA`, one rounding, as the reference's `fmaf`).
macro_rules! fuse_lane {
    ($lane:literal) => {
        concat!(
            "vmov s1, {t4}\n",
            "vcvt.f32.s32 s1, s1\n",
            "vfma.f32 ",
            $lane,
            ", s0, s1\n"
        )
    };
}

/// One lane from raw bytes: four signed weight bytes in register `$w`, four activation
/// bytes in {t1}. `SXTB16` sign-extends bytes 0, 2 (then, rotated, 1, 3) to halfword pairs;
/// `SMUAD` + `SMLAD` sum the four exact products.
macro_rules! lane_from_bytes {
    ($w:literal, $lane:literal) => {
        concat!(
            "sxtb16 {t2}, ",
            $w,
            "\n",
            "sxtb16 {t3}, {t1}\n",
            "smuad {t4}, {t2}, {t3}\n",
            "sxtb16 {t2}, ",
            $w,
            ", ror #8\n",
            "sxtb16 {t3}, {t1}, ror #8\n",
            "smlad {t4}, {t2}, {t3}, {t4}\n",
            fuse_lane!($lane)
        )
    };
}

/// Four Q4_0 weight bytes at `[w + $off]` as signed quants: the low nibbles (elements
/// j..j+4) in {t0}, the high nibbles (elements j+16..j+20) in {t5}, each minus 8 (`SSUB8`).
macro_rules! unpack_nibbles {
    ($off:literal) => {
        concat!(
            "ldr {t0}, [{w}, #",
            $off,
            "]\n",
            "lsr {t5}, {t0}, #4\n",
            "and {t0}, {t0}, #0x0F0F0F0F\n",
            "and {t5}, {t5}, #0x0F0F0F0F\n",
            "ssub8 {t0}, {t0}, {eights}\n",
            "ssub8 {t5}, {t5}, {eights}\n"
        )
    };
}

/// Q8_0 x Q8_0, lane `$lane`: weight and activation bytes at offset `$off` of their blocks.
macro_rules! q8_lane {
    ($off:literal, $lane:literal) => {
        concat!(
            "ldr {t0}, [{w}, #",
            $off,
            "]\n",
            "ldr {t1}, [{x}, #",
            $off,
            "]\n",
            lane_from_bytes!("{t0}", $lane)
        )
    };
}

/// Q4_0 x Q8_0, one weight word at `$off`: its low nibbles against activation bytes at
/// `$xlo` into `$lo`, its high nibbles against `$xhi` into `$hi`.
macro_rules! q4_word {
    ($off:literal, $xlo:literal, $lo:literal, $xhi:literal, $hi:literal) => {
        concat!(
            unpack_nibbles!($off),
            "ldr {t1}, [{x}, #",
            $xlo,
            "]\n",
            lane_from_bytes!("{t0}", $lo),
            "ldr {t1}, [{x}, #",
            $xhi,
            "]\n",
            lane_from_bytes!("{t5}", $hi)
        )
    };
}

/// Q8_0 x Q8_0 over `blocks` (at least 1) blocks.
///
/// # Safety
/// `w` and `x` each hold `blocks` Q8_0 blocks (34 bytes); `blocks >= 1`.
pub(crate) unsafe fn dot_q8_0(w: &[u8], x: &[u8], blocks: usize) -> f32 {
    let mut lanes = [0.0f32; LANES];
    unsafe {
        asm!(
            zero_lanes!(),
            "2:",
            block_scale!(),
            q8_lane!(2, "s16"),
            q8_lane!(6, "s17"),
            q8_lane!(10, "s18"),
            q8_lane!(14, "s19"),
            q8_lane!(18, "s20"),
            q8_lane!(22, "s21"),
            q8_lane!(26, "s22"),
            q8_lane!(30, "s23"),
            "adds {w}, #34",
            "adds {x}, #34",
            "subs {n}, #1",
            "bne 2b",
            "vstmia {out}, {{s16-s23}}",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.as_ptr() => _,
            n = inout(reg) blocks => _,
            out = in(reg) lanes.as_mut_ptr(),
            t0 = out(reg) _,
            t1 = out(reg) _,
            t2 = out(reg) _,
            t3 = out(reg) _,
            t4 = out(reg) _,
            out("s0") _, out("s1") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            options(nostack),
        );
    }
    hsum(&lanes)
}

/// Q4_0 x Q8_0 over `blocks` (at least 1) blocks.
///
/// # Safety
/// `w` holds `blocks` Q4_0 blocks (18 bytes) and `x` as many Q8_0 blocks; `blocks >= 1`.
pub(crate) unsafe fn dot_q4_0(w: &[u8], x: &[u8], blocks: usize) -> f32 {
    let mut lanes = [0.0f32; LANES];
    unsafe {
        asm!(
            zero_lanes!(),
            "2:",
            block_scale!(),
            q4_word!(2, 2, "s16", 18, "s20"),
            q4_word!(6, 6, "s17", 22, "s21"),
            q4_word!(10, 10, "s18", 26, "s22"),
            q4_word!(14, 14, "s19", 30, "s23"),
            "adds {w}, #18",
            "adds {x}, #34",
            "subs {n}, #1",
            "bne 2b",
            "vstmia {out}, {{s16-s23}}",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.as_ptr() => _,
            n = inout(reg) blocks => _,
            out = in(reg) lanes.as_mut_ptr(),
            eights = in(reg) 0x0808_0808u32,
            t0 = out(reg) _,
            t1 = out(reg) _,
            t2 = out(reg) _,
            t3 = out(reg) _,
            t4 = out(reg) _,
            t5 = out(reg) _,
            out("s0") _, out("s1") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            options(nostack),
        );
    }
    hsum(&lanes)
}

/// Blocks of activation prepared on the stack (512 columns); wider inputs use the
/// unprepared row kernels.
pub(crate) const MAX_PREPARED_BLOCKS: usize = 16;

/// Words per prepared block: the f32 scale, then for each weight word `k` (0..4) the
/// sign-extended halfword pairs of lane `k` (elements 0, 2 and 1, 3 of the lane, as
/// `SXTB16` makes them) and of lane `k + 4`. That is the order in which a weight word's
/// two lanes consume them, so the row kernels read the activation with one `LDM` per
/// weight word.
const PREPARED_WORDS: usize = 1 + 2 * LANES;

/// Room for the largest prepared activation.
pub(crate) type PreparedBuf = [u32; PREPARED_WORDS * MAX_PREPARED_BLOCKS];

/// An activation unpacked once per matrix-vector product (see [`PREPARED_WORDS`]), so
/// that each row's inner loop loads ready halfword pairs instead of unpacking them again.
pub(crate) struct Prepared<'b> {
    words: &'b PreparedBuf,
}

/// Lanes are cleared from here at each row (VFP has no immediate 0.0; one `VLDM` is
/// cheaper than eight moves).
static ZERO_LANES: [f32; 2 * LANES] = [0.0; 2 * LANES];

/// The activation bytes of lanes `k` (at `$lo` in the block at `$x`) and `k + 4` (at
/// `$hi`) as halfword pairs, stored in the order the row kernels read them.
macro_rules! prepare_word {
    ($x:literal, $lo:literal, $hi:literal) => {
        concat!(
            "ldr {t0}, [",
            $x,
            ", #",
            $lo,
            "]\n",
            "ldr {t1}, [",
            $x,
            ", #",
            $hi,
            "]\n",
            "sxtb16 r0, {t0}\n",
            "sxtb16 r1, {t0}, ror #8\n",
            "sxtb16 r2, {t1}\n",
            "sxtb16 r3, {t1}, ror #8\n",
            "stmia {p}!, {{r0-r3}}\n"
        )
    };
}

/// The lane sums in r0 (lane `$lo`) and r2 (lane `$hi`) fused into the lanes:
/// `lane += s0 x sum`. `$fixed` is empty for plain integer sums, or `, #f` for sums scaled
/// by `2^f`: the fixed-point `VCVT` divides by the power of two exactly, so the converted
/// sums equal the reference's integers either way.
macro_rules! fuse_pair {
    ($fixed:literal, $lo:literal, $hi:literal) => {
        concat!(
            "vmov s2, s3, r0, r2\n",
            "vcvt.f32.s32 s2, s2",
            $fixed,
            "\n",
            "vcvt.f32.s32 s3, s3",
            $fixed,
            "\n",
            "vfma.f32 ",
            $lo,
            ", s0, s2\n",
            "vfma.f32 ",
            $hi,
            ", s0, s3\n"
        )
    };
}

/// One Q4_0 weight word (loaded by `$load`) against its two lanes' prepared pairs.
///
/// The word holds elements `4k .. 4k+4` in its low nibbles and `4k+16 .. 4k+20` in its
/// high ones, each stored as `q + 8`. XOR with 8 turns a nibble into the 4-bit two's
/// complement of `q`; masked into the top nibble of a halfword (`0xF000F000`) it reads as
/// the signed 16-bit `q x 4096`, so one shift-and-mask per pair replaces unpacking, sign
/// fixing and extension. The sums come out scaled by 2^12 (at most 2^24: no overflow).
macro_rules! q4_prepared_word {
    ($load:literal, $lo:literal, $hi:literal) => {
        concat!(
            "ldr {u}, ",
            $load,
            "\n",
            "eor {u}, {u}, #0x88888888\n",
            "ldmia {x}!, {{r0-r3}}\n",
            "and {p}, {m}, {u}, lsl #12\n",
            "smuad r0, {p}, r0\n",
            "and {p}, {m}, {u}, lsl #4\n",
            "smlad r0, {p}, r1, r0\n",
            "and {p}, {m}, {u}, lsl #8\n",
            "smuad r2, {p}, r2\n",
            "and {p}, {u}, {m}\n",
            "smlad r2, {p}, r3, r2\n",
            fuse_pair!(", #12", $lo, $hi)
        )
    };
}

/// One Q8_0 weight word pair (lane `k` by `$load_lo`, lane `k + 4` by `$load_hi`) against
/// the lanes' prepared pairs.
macro_rules! q8_prepared_word {
    ($load_lo:literal, $load_hi:literal, $lo:literal, $hi:literal) => {
        concat!(
            "ldr {u}, ",
            $load_lo,
            "\n",
            "ldr {m}, ",
            $load_hi,
            "\n",
            "ldmia {x}!, {{r0-r3}}\n",
            "sxtb16 {p}, {u}\n",
            "smuad r0, {p}, r0\n",
            "sxtb16 {p}, {u}, ror #8\n",
            "smlad r0, {p}, r1, r0\n",
            "sxtb16 {p}, {m}\n",
            "smuad r2, {p}, r2\n",
            "sxtb16 {p}, {m}, ror #8\n",
            "smlad r2, {p}, r3, r2\n",
            fuse_pair!("", $lo, $hi)
        )
    };
}

/// The block scale `d_w x d_x` into s0: the weight block's f16 scale (the pointer is
/// moved onto the block by the load), the prepared activation's f32 one.
macro_rules! row_block_scale {
    () => {
        "ldrh {u}, [{w}, #4]!\n vmov s0, {u}\n vcvtb.f32.f16 s0, s0\n vldmia {x}!, {{s1}}\n vmul.f32 s0, s0, s1"
    };
}

/// Per row: restore the activation pointer and block count, clear the lanes.
macro_rules! row_start {
    () => {
        "vmov {x}, s4\n vmov {n}, s5\n vmov {u}, s6\n vldmia {u}, {{s16-s23}}"
    };
}

/// Per row: the canonical horizontal sum of the lanes, stored to the next output.
macro_rules! row_end {
    () => {
        "vadd.f32 s1, s16, s20\n vadd.f32 s2, s18, s22\n vadd.f32 s1, s1, s2\n vadd.f32 s2, s17, s21\n vadd.f32 s3, s19, s23\n vadd.f32 s2, s2, s3\n vadd.f32 s1, s1, s2\n vstmia {out}!, {{s1}}"
    };
}

/// Unpacks `blocks` (1 to [`MAX_PREPARED_BLOCKS`]) Q8_0 activation blocks into `buf`.
///
/// # Safety
/// `x` holds at least `blocks` Q8_0 blocks; `1 <= blocks <= MAX_PREPARED_BLOCKS`.
pub(crate) unsafe fn prepare<'b>(
    x: &[u8],
    blocks: usize,
    buf: &'b mut core::mem::MaybeUninit<PreparedBuf>,
) -> Prepared<'b> {
    unsafe {
        asm!(
            "2:",
            "ldrh {t0}, [{x}]",
            "vmov s0, {t0}",
            "vcvtb.f32.f16 s0, s0",
            "vstmia {p}!, {{s0}}",
            prepare_word!("{x}", 2, 18),
            prepare_word!("{x}", 6, 22),
            prepare_word!("{x}", 10, 26),
            prepare_word!("{x}", 14, 30),
            "adds {x}, #34",
            "subs {n}, #1",
            "bne 2b",
            x = inout(reg) x.as_ptr() => _,
            n = inout(reg) blocks => _,
            p = inout(reg) buf.as_mut_ptr().cast::<u32>() => _,
            t0 = out(reg) _,
            t1 = out(reg) _,
            out("r0") _, out("r1") _, out("r2") _, out("r3") _,
            out("s0") _,
            options(nostack),
        );
        // SAFETY: the loop above wrote the first `blocks` blocks, all that the row
        // kernels read; the rest of the buffer is never read.
        Prepared {
            words: buf.assume_init_ref(),
        }
    }
}

/// `out[r] = row_r . x` for `rows` Q4_0 rows of `blocks` blocks against a prepared
/// activation, the row loop in assembly.
///
/// # Safety
/// `w` holds `rows x blocks` Q4_0 blocks, `out` at least `rows` entries, `x` was prepared
/// from at least `blocks` blocks; `rows >= 1`, `1 <= blocks <= MAX_PREPARED_BLOCKS`.
pub(crate) unsafe fn matvec_q4_0_prepared(
    w: &[u8],
    rows: usize,
    x: &Prepared<'_>,
    blocks: usize,
    out: &mut [f32],
) {
    unsafe {
        asm!(
            "vmov s4, {x}",
            "vmov s5, {n}",
            "vmov s6, {u}",
            // The first block load pre-increments by 4 onto the block.
            "subs {w}, #4",
            "3:",
            row_start!(),
            "2:",
            row_block_scale!(),
            q4_prepared_word!("[{w}, #2]", "s16", "s20"),
            q4_prepared_word!("[{w}, #6]", "s17", "s21"),
            q4_prepared_word!("[{w}, #10]", "s18", "s22"),
            // Leaves the pointer 4 bytes before the next block (18 bytes on).
            q4_prepared_word!("[{w}, #14]!", "s19", "s23"),
            "subs {n}, #1",
            "bne 2b",
            row_end!(),
            "subs {rows}, #1",
            "bne 3b",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.words.as_ptr() => _,
            n = inout(reg) blocks => _,
            u = inout(reg) ZERO_LANES.as_ptr() => _,
            rows = inout(reg) rows => _,
            out = inout(reg) out.as_mut_ptr() => _,
            m = in(reg) 0xF000_F000u32,
            p = out(reg) _,
            out("r0") _, out("r1") _, out("r2") _, out("r3") _,
            out("s0") _, out("s1") _, out("s2") _, out("s3") _,
            out("s4") _, out("s5") _, out("s6") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            options(nostack),
        );
    }
}

/// `out[r] = row_r . x` for `rows` Q8_0 rows (see [`matvec_q4_0_prepared`]).
///
/// # Safety
/// As [`matvec_q4_0_prepared`], with Q8_0 blocks.
pub(crate) unsafe fn matvec_q8_0_prepared(
    w: &[u8],
    rows: usize,
    x: &Prepared<'_>,
    blocks: usize,
    out: &mut [f32],
) {
    unsafe {
        asm!(
            "vmov s4, {x}",
            "vmov s5, {n}",
            "vmov s6, {u}",
            "subs {w}, #4",
            "3:",
            row_start!(),
            "2:",
            row_block_scale!(),
            q8_prepared_word!("[{w}, #2]", "[{w}, #18]", "s16", "s20"),
            q8_prepared_word!("[{w}, #6]", "[{w}, #22]", "s17", "s21"),
            q8_prepared_word!("[{w}, #10]", "[{w}, #26]", "s18", "s22"),
            // Leaves the pointer 4 bytes before the next block (34 bytes on).
            q8_prepared_word!("[{w}, #14]", "[{w}, #30]!", "s19", "s23"),
            "subs {n}, #1",
            "bne 2b",
            row_end!(),
            "subs {rows}, #1",
            "bne 3b",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.words.as_ptr() => _,
            n = inout(reg) blocks => _,
            u = inout(reg) ZERO_LANES.as_ptr() => _,
            rows = inout(reg) rows => _,
            out = inout(reg) out.as_mut_ptr() => _,
            m = out(reg) _,
            p = out(reg) _,
            out("r0") _, out("r1") _, out("r2") _, out("r3") _,
            out("s0") _, out("s1") _, out("s2") _, out("s3") _,
            out("s4") _, out("s5") _, out("s6") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            options(nostack),
        );
    }
}

/// Words per block of a prepared pair of activations: both f32 scales, then per weight
/// word `k` the first activation's four pair words and the second's (see
/// [`PREPARED_WORDS`]).
const PAIR_WORDS: usize = 2 * PREPARED_WORDS;

/// Room for the largest prepared pair.
pub(crate) type PairBuf = [u32; PAIR_WORDS * MAX_PREPARED_BLOCKS];

/// Two activations unpacked and interleaved for [`matvec_q4_0_pair`].
pub(crate) struct PreparedPair<'b> {
    words: &'b PairBuf,
}

/// Unpacks two activations of `blocks` Q8_0 blocks each, interleaved by weight word.
///
/// # Safety
/// `a` and `b` each hold at least `blocks` Q8_0 blocks; `1 <= blocks <= MAX_PREPARED_BLOCKS`.
pub(crate) unsafe fn prepare_pair<'b>(
    a: &[u8],
    b: &[u8],
    blocks: usize,
    buf: &'b mut core::mem::MaybeUninit<PairBuf>,
) -> PreparedPair<'b> {
    unsafe {
        asm!(
            "2:",
            "ldrh {t0}, [{a}]",
            "ldrh {t1}, [{b}]",
            "vmov s0, {t0}",
            "vmov s1, {t1}",
            "vcvtb.f32.f16 s0, s0",
            "vcvtb.f32.f16 s1, s1",
            "vstmia {p}!, {{s0-s1}}",
            prepare_word!("{a}", 2, 18),
            prepare_word!("{b}", 2, 18),
            prepare_word!("{a}", 6, 22),
            prepare_word!("{b}", 6, 22),
            prepare_word!("{a}", 10, 26),
            prepare_word!("{b}", 10, 26),
            prepare_word!("{a}", 14, 30),
            prepare_word!("{b}", 14, 30),
            "adds {a}, #34",
            "adds {b}, #34",
            "subs {n}, #1",
            "bne 2b",
            a = inout(reg) a.as_ptr() => _,
            b = inout(reg) b.as_ptr() => _,
            n = inout(reg) blocks => _,
            p = inout(reg) buf.as_mut_ptr().cast::<u32>() => _,
            t0 = out(reg) _,
            t1 = out(reg) _,
            out("r0") _, out("r1") _, out("r2") _, out("r3") _,
            out("s0") _, out("s1") _,
            options(nostack),
        );
        // SAFETY: as in `prepare`: the first `blocks` blocks, all that is read, are written.
        PreparedPair {
            words: buf.assume_init_ref(),
        }
    }
}

/// One activation of a pair against a weight word's unpacked pairs (in {p0}-{p3}): its
/// lanes `$lo`, `$hi` scaled by `$d`.
macro_rules! q4_pair_token {
    ($d:literal, $lo:literal, $hi:literal) => {
        concat!(
            "ldmia {x}!, {{r0-r3}}\n",
            "smuad r0, {p0}, r0\n",
            "smlad r0, {p1}, r1, r0\n",
            "smuad r2, {p2}, r2\n",
            "smlad r2, {p3}, r3, r2\n",
            "vmov s4, s5, r0, r2\n",
            "vcvt.f32.s32 s4, s4, #12\n",
            "vcvt.f32.s32 s5, s5, #12\n",
            "vfma.f32 ",
            $lo,
            ", ",
            $d,
            ", s4\n",
            "vfma.f32 ",
            $hi,
            ", ",
            $d,
            ", s5\n"
        )
    };
}

/// One Q4_0 weight word (loaded by `$load`), unpacked once (see [`q4_prepared_word`]) into
/// {p0}-{p3} and used by both activations.
macro_rules! q4_pair_word {
    ($load:literal, $a_lo:literal, $a_hi:literal, $b_lo:literal, $b_hi:literal) => {
        concat!(
            "ldr {p3}, ",
            $load,
            "\n",
            "eor {p3}, {p3}, #0x88888888\n",
            "and {p0}, {m}, {p3}, lsl #12\n",
            "and {p1}, {m}, {p3}, lsl #4\n",
            "and {p2}, {m}, {p3}, lsl #8\n",
            "and {p3}, {p3}, {m}\n",
            q4_pair_token!("s1", $a_lo, $a_hi),
            q4_pair_token!("s2", $b_lo, $b_hi)
        )
    };
}

/// `out0[r] = row_r . a`, `out1[r] = row_r . b` for `rows` Q4_0 rows: each weight block is
/// loaded and unpacked once for both activations (the prefill's batched product). Each
/// output is summed exactly as [`matvec_q4_0_prepared`] sums it.
///
/// # Safety
/// `w` holds `rows x blocks` Q4_0 blocks, `out0` and `out1` at least `rows` entries each,
/// `x` was prepared from at least `blocks` blocks per activation; `rows >= 1`,
/// `1 <= blocks <= MAX_PREPARED_BLOCKS`.
pub(crate) unsafe fn matvec_q4_0_pair(
    w: &[u8],
    rows: usize,
    x: &PreparedPair<'_>,
    blocks: usize,
    out0: &mut [f32],
    out1: &mut [f32],
) {
    unsafe {
        asm!(
            // Row state kept in FP registers (the core registers all serve the block loop):
            // s6 activation, s7 / s8 outputs, s9 rows left, s10 blocks, s11 zero lanes.
            "vmov s6, {x}",
            "vmov s7, {p1}",
            "vmov s8, {p2}",
            "vmov s9, {p3}",
            "vmov s10, {n}",
            "vmov s11, {p0}",
            "subs {w}, #4",
            "3:",
            "vmov {x}, s6",
            "vmov {n}, s10",
            "vmov {p0}, s11",
            "vldmia {p0}, {{s16-s31}}",
            "2:",
            "ldrh {p0}, [{w}, #4]!",
            "vmov s0, {p0}",
            "vcvtb.f32.f16 s0, s0",
            "vldmia {x}!, {{s1-s2}}",
            "vmul.f32 s1, s0, s1",
            "vmul.f32 s2, s0, s2",
            q4_pair_word!("[{w}, #2]", "s16", "s20", "s24", "s28"),
            q4_pair_word!("[{w}, #6]", "s17", "s21", "s25", "s29"),
            q4_pair_word!("[{w}, #10]", "s18", "s22", "s26", "s30"),
            q4_pair_word!("[{w}, #14]!", "s19", "s23", "s27", "s31"),
            "subs {n}, #1",
            "bne 2b",
            // The canonical horizontal sums of both lane sets.
            "vadd.f32 s1, s16, s20",
            "vadd.f32 s2, s18, s22",
            "vadd.f32 s1, s1, s2",
            "vadd.f32 s2, s17, s21",
            "vadd.f32 s3, s19, s23",
            "vadd.f32 s2, s2, s3",
            "vadd.f32 s1, s1, s2",
            "vadd.f32 s2, s24, s28",
            "vadd.f32 s3, s26, s30",
            "vadd.f32 s2, s2, s3",
            "vadd.f32 s3, s25, s29",
            "vadd.f32 s4, s27, s31",
            "vadd.f32 s3, s3, s4",
            "vadd.f32 s2, s2, s3",
            "vmov {p0}, s7",
            "vstmia {p0}!, {{s1}}",
            "vmov s7, {p0}",
            "vmov {p0}, s8",
            "vstmia {p0}!, {{s2}}",
            "vmov s8, {p0}",
            "vmov {p0}, s9",
            "subs {p0}, #1",
            "vmov s9, {p0}",
            "bne 3b",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.words.as_ptr() => _,
            n = inout(reg) blocks => _,
            m = in(reg) 0xF000_F000u32,
            p0 = inout(reg) ZERO_LANES.as_ptr() => _,
            p1 = inout(reg) out0.as_mut_ptr() => _,
            p2 = inout(reg) out1.as_mut_ptr() => _,
            p3 = inout(reg) rows => _,
            out("r0") _, out("r1") _, out("r2") _, out("r3") _,
            out("s0") _, out("s1") _, out("s2") _, out("s3") _,
            out("s4") _, out("s5") _, out("s6") _, out("s7") _,
            out("s8") _, out("s9") _, out("s10") _, out("s11") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            out("s24") _, out("s25") _, out("s26") _, out("s27") _,
            out("s28") _, out("s29") _, out("s30") _, out("s31") _,
            options(nostack),
        );
    }
}
