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

/// One lane against a prepared activation: the weights in register `$w`, the activation's
/// halfword pairs (bytes 0, 2 and 1, 3) already in {t1}, {t2}.
macro_rules! lane_from_pairs {
    ($w:literal, $lane:literal) => {
        concat!(
            "sxtb16 {t3}, ",
            $w,
            "\n",
            "smuad {t4}, {t3}, {t1}\n",
            "sxtb16 {t3}, ",
            $w,
            ", ror #8\n",
            "smlad {t4}, {t3}, {t2}, {t4}\n",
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

/// Q8_0 x prepared, lane `$lane`: weight bytes at `$off`, the lane's pairs at `$xoff`.
macro_rules! q8_prepared_lane {
    ($off:literal, $xoff:literal, $lane:literal) => {
        concat!(
            "ldr {t0}, [{w}, #",
            $off,
            "]\n",
            "ldrd {t1}, {t2}, [{x}, #",
            $xoff,
            "]\n",
            lane_from_pairs!("{t0}", $lane)
        )
    };
}

/// Q4_0 x prepared, one weight word at `$off`: low nibbles against the pairs at `$xlo`
/// into `$lo`, high nibbles against the pairs at `$xhi` into `$hi`.
macro_rules! q4_prepared_word {
    ($off:literal, $xlo:literal, $lo:literal, $xhi:literal, $hi:literal) => {
        concat!(
            unpack_nibbles!($off),
            "ldrd {t1}, {t2}, [{x}, #",
            $xlo,
            "]\n",
            lane_from_pairs!("{t0}", $lo),
            "ldrd {t1}, {t2}, [{x}, #",
            $xhi,
            "]\n",
            lane_from_pairs!("{t5}", $hi)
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

/// Words per prepared block: the f32 scale, then per lane the sign-extended byte pairs
/// (elements 0, 2 and 1, 3 of the lane as two 16-bit halves each, as `SXTB16` makes them).
const PREPARED_WORDS: usize = 1 + 2 * LANES;

/// An activation unpacked once per matrix-vector product, so that each row's inner loop
/// loads two ready halfword pairs per lane instead of unpacking them again.
pub(crate) struct Prepared {
    words: [u32; PREPARED_WORDS * MAX_PREPARED_BLOCKS],
}

/// Two bytes as the two signed 16-bit halves of a word (`SXTB16` of bytes a, b).
fn pair(a: u8, b: u8) -> u32 {
    u32::from(i16::from(a as i8) as u16) | (u32::from(i16::from(b as i8) as u16) << 16)
}

impl Prepared {
    /// Unpacks `blocks` (at most [`MAX_PREPARED_BLOCKS`]) Q8_0 activation blocks.
    pub(crate) fn new(x: &[u8], blocks: usize) -> Prepared {
        let mut p = Prepared {
            words: [0; PREPARED_WORDS * MAX_PREPARED_BLOCKS],
        };
        for (b, block) in x
            .chunks_exact(crate::quant::q8_0::BLOCK_BYTES)
            .take(blocks.min(MAX_PREPARED_BLOCKS))
            .enumerate()
        {
            let Some(dst) = p
                .words
                .get_mut(b * PREPARED_WORDS..(b + 1) * PREPARED_WORDS)
            else {
                break;
            };
            if let ([d0, d1, qs @ ..], [scale, lanes @ ..]) = (block, dst) {
                *scale = crate::quant::f16::decode([*d0, *d1]).to_bits();
                for (q, w) in qs.chunks_exact(4).zip(lanes.chunks_exact_mut(2)) {
                    if let ([q0, q1, q2, q3], [w02, w13]) = (q, w) {
                        *w02 = pair(*q0, *q2);
                        *w13 = pair(*q1, *q3);
                    }
                }
            }
        }
        p
    }

    fn ptr(&self) -> *const u32 {
        self.words.as_ptr()
    }
}

/// Loads the block scale product `d_w x d_x` into s0 (the activation's scale prepared).
macro_rules! prepared_scale {
    () => {
        "ldrh {t0}, [{w}]\n vmov s0, {t0}\n vcvtb.f32.f16 s0, s0\n vldr s1, [{x}]\n vmul.f32 s0, s0, s1"
    };
}

/// Q8_0 row x prepared activation over `blocks` (1 to [`MAX_PREPARED_BLOCKS`]) blocks.
///
/// # Safety
/// `w` holds `blocks` Q8_0 blocks; `x` was prepared from at least `blocks` blocks.
pub(crate) unsafe fn dot_q8_0_prepared(w: &[u8], x: &Prepared, blocks: usize) -> f32 {
    let mut lanes = [0.0f32; LANES];
    unsafe {
        asm!(
            zero_lanes!(),
            "2:",
            prepared_scale!(),
            q8_prepared_lane!(2, 4, "s16"),
            q8_prepared_lane!(6, 12, "s17"),
            q8_prepared_lane!(10, 20, "s18"),
            q8_prepared_lane!(14, 28, "s19"),
            q8_prepared_lane!(18, 36, "s20"),
            q8_prepared_lane!(22, 44, "s21"),
            q8_prepared_lane!(26, 52, "s22"),
            q8_prepared_lane!(30, 60, "s23"),
            "adds {w}, #34",
            "adds {x}, #68",
            "subs {n}, #1",
            "bne 2b",
            "vstmia {out}, {{s16-s23}}",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.ptr() => _,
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

/// Q4_0 row x prepared activation over `blocks` (1 to [`MAX_PREPARED_BLOCKS`]) blocks.
///
/// # Safety
/// `w` holds `blocks` Q4_0 blocks; `x` was prepared from at least `blocks` blocks.
pub(crate) unsafe fn dot_q4_0_prepared(w: &[u8], x: &Prepared, blocks: usize) -> f32 {
    let mut lanes = [0.0f32; LANES];
    unsafe {
        asm!(
            zero_lanes!(),
            "2:",
            prepared_scale!(),
            q4_prepared_word!(2, 4, "s16", 36, "s20"),
            q4_prepared_word!(6, 12, "s17", 44, "s21"),
            q4_prepared_word!(10, 20, "s18", 52, "s22"),
            q4_prepared_word!(14, 28, "s19", 60, "s23"),
            "adds {w}, #18",
            "adds {x}, #68",
            "subs {n}, #1",
            "bne 2b",
            "vstmia {out}, {{s16-s23}}",
            w = inout(reg) w.as_ptr() => _,
            x = inout(reg) x.ptr() => _,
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
