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
            "ldr {t0}, [{w}, #2]",
            "ldr {t1}, [{x}, #2]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s16, s0, s1",
            "ldr {t0}, [{w}, #6]",
            "ldr {t1}, [{x}, #6]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s17, s0, s1",
            "ldr {t0}, [{w}, #10]",
            "ldr {t1}, [{x}, #10]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s18, s0, s1",
            "ldr {t0}, [{w}, #14]",
            "ldr {t1}, [{x}, #14]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s19, s0, s1",
            "ldr {t0}, [{w}, #18]",
            "ldr {t1}, [{x}, #18]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s20, s0, s1",
            "ldr {t0}, [{w}, #22]",
            "ldr {t1}, [{x}, #22]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s21, s0, s1",
            "ldr {t0}, [{w}, #26]",
            "ldr {t1}, [{x}, #26]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s22, s0, s1",
            "ldr {t0}, [{w}, #30]",
            "ldr {t1}, [{x}, #30]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s23, s0, s1",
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
            "ldr {t0}, [{w}, #2]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldr {t1}, [{x}, #2]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s16, s0, s1",
            "ldr {t1}, [{x}, #18]",
            "sxtb16 {t2}, {t5}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t5}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s20, s0, s1",
            "ldr {t0}, [{w}, #6]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldr {t1}, [{x}, #6]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s17, s0, s1",
            "ldr {t1}, [{x}, #22]",
            "sxtb16 {t2}, {t5}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t5}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s21, s0, s1",
            "ldr {t0}, [{w}, #10]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldr {t1}, [{x}, #10]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s18, s0, s1",
            "ldr {t1}, [{x}, #26]",
            "sxtb16 {t2}, {t5}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t5}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s22, s0, s1",
            "ldr {t0}, [{w}, #14]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldr {t1}, [{x}, #14]",
            "sxtb16 {t2}, {t0}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t0}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s19, s0, s1",
            "ldr {t1}, [{x}, #30]",
            "sxtb16 {t2}, {t5}",
            "sxtb16 {t3}, {t1}",
            "smuad {t4}, {t2}, {t3}",
            "sxtb16 {t2}, {t5}, ror #8",
            "sxtb16 {t3}, {t1}, ror #8",
            "smlad {t4}, {t2}, {t3}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s23, s0, s1",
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
                *scale = crate::quant::f16_bits_to_f32(u16::from_le_bytes([*d0, *d1])).to_bits();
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
            "ldr {t0}, [{w}, #2]",
            "ldrd {t1}, {t2}, [{x}, #4]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s16, s0, s1",
            "ldr {t0}, [{w}, #6]",
            "ldrd {t1}, {t2}, [{x}, #12]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s17, s0, s1",
            "ldr {t0}, [{w}, #10]",
            "ldrd {t1}, {t2}, [{x}, #20]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s18, s0, s1",
            "ldr {t0}, [{w}, #14]",
            "ldrd {t1}, {t2}, [{x}, #28]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s19, s0, s1",
            "ldr {t0}, [{w}, #18]",
            "ldrd {t1}, {t2}, [{x}, #36]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s20, s0, s1",
            "ldr {t0}, [{w}, #22]",
            "ldrd {t1}, {t2}, [{x}, #44]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s21, s0, s1",
            "ldr {t0}, [{w}, #26]",
            "ldrd {t1}, {t2}, [{x}, #52]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s22, s0, s1",
            "ldr {t0}, [{w}, #30]",
            "ldrd {t1}, {t2}, [{x}, #60]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s23, s0, s1",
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
            "ldr {t0}, [{w}, #2]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldrd {t1}, {t2}, [{x}, #4]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s16, s0, s1",
            "ldrd {t1}, {t2}, [{x}, #36]",
            "sxtb16 {t3}, {t5}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t5}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s20, s0, s1",
            "ldr {t0}, [{w}, #6]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldrd {t1}, {t2}, [{x}, #12]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s17, s0, s1",
            "ldrd {t1}, {t2}, [{x}, #44]",
            "sxtb16 {t3}, {t5}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t5}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s21, s0, s1",
            "ldr {t0}, [{w}, #10]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldrd {t1}, {t2}, [{x}, #20]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s18, s0, s1",
            "ldrd {t1}, {t2}, [{x}, #52]",
            "sxtb16 {t3}, {t5}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t5}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s22, s0, s1",
            "ldr {t0}, [{w}, #14]",
            "lsr {t5}, {t0}, #4",
            "and {t0}, {t0}, #0x0F0F0F0F",
            "and {t5}, {t5}, #0x0F0F0F0F",
            "ssub8 {t0}, {t0}, {eights}",
            "ssub8 {t5}, {t5}, {eights}",
            "ldrd {t1}, {t2}, [{x}, #28]",
            "sxtb16 {t3}, {t0}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t0}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s19, s0, s1",
            "ldrd {t1}, {t2}, [{x}, #60]",
            "sxtb16 {t3}, {t5}",
            "smuad {t4}, {t3}, {t1}",
            "sxtb16 {t3}, {t5}, ror #8",
            "smlad {t4}, {t3}, {t2}, {t4}",
            "vmov s1, {t4}",
            "vcvt.f32.s32 s1, s1",
            "vfma.f32 s23, s0, s1",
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
