//! Quantized dot products: Q8_0 x Q8_0 and Q4_0 x Q8_0, by a selectable [`Kernel`].
//!
//! Every kernel computes the same sum in the same order (see [`reference`](self)), so the
//! choice changes speed only: results are bit-identical across kernels and targets.

mod reference;

#[cfg(drivelm_cortex_m_dsp)]
mod cortex_m;
#[cfg(target_arch = "x86_64")]
mod x86;

use super::{q8_0, DType, QuantError};

/// An implementation of the quantized dot products.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Kernel {
    /// Portable Rust (software FMA): the definition.
    Reference,
    /// x86-64 AVX2 integer products + FMA lanes (chosen at run time when the CPU has them).
    Avx2Fma,
    /// x86-64 AVX-512 VNNI (`vpdpbusd`) integer products + FMA lanes, eight rows at a time.
    Avx512Vnni,
    /// Cortex-M4F / M7 DSP multiply-accumulate + FPv4 FMA (thumbv7em-none-eabihf).
    CortexMDsp,
}

impl Kernel {
    /// Every kernel, available here or not.
    pub const ALL: [Kernel; 4] = [
        Kernel::Reference,
        Kernel::Avx2Fma,
        Kernel::Avx512Vnni,
        Kernel::CortexMDsp,
    ];

    /// Short name for reports.
    pub const fn name(self) -> &'static str {
        match self {
            Kernel::Reference => "reference",
            Kernel::Avx2Fma => "avx2-fma",
            Kernel::Avx512Vnni => "avx512-vnni",
            Kernel::CortexMDsp => "cortex-m-dsp",
        }
    }

    /// The kernel of a [`Kernel::name`] (how benches and the host's `DRIVELM_KERNEL`
    /// pin one).
    pub fn from_name(name: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether this kernel runs on this target and CPU.
    pub fn is_available(self) -> bool {
        match self {
            Kernel::Reference => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => x86::avx2_available(),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512Vnni => x86::avx512_available(),
            #[cfg(drivelm_cortex_m_dsp)]
            Kernel::CortexMDsp => true,
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// The fastest kernel available here.
    pub fn best() -> Kernel {
        [Kernel::CortexMDsp, Kernel::Avx512Vnni, Kernel::Avx2Fma]
            .into_iter()
            .find(|k| k.is_available())
            .unwrap_or(Kernel::Reference)
    }

    /// The kernels a measurement covers: the one `pin` names (which must run here), or
    /// else every fast kernel available here (the reference when there is none).
    pub fn selection(pin: Option<&str>) -> Result<heapless::Vec<Kernel, 4>, KernelPinError> {
        let mut out = heapless::Vec::new();
        if let Some(name) = pin {
            let k = Kernel::from_name(name).ok_or(KernelPinError::Unknown)?;
            if !k.is_available() {
                return Err(KernelPinError::Unavailable(k));
            }
            let _ = out.push(k);
            return Ok(out);
        }
        for k in [Kernel::CortexMDsp, Kernel::Avx512Vnni, Kernel::Avx2Fma] {
            if k.is_available() {
                let _ = out.push(k);
            }
        }
        if out.is_empty() {
            let _ = out.push(Kernel::Reference);
        }
        Ok(out)
    }

    /// Whether this kernel reads the packed layout (`quant::packed`) faster than the ggml
    /// rows: the x86 kernels, which have packed paths.
    pub const fn prefers_packed(self) -> bool {
        matches!(self, Kernel::Avx2Fma | Kernel::Avx512Vnni)
    }

    /// A kernel that can run here: `self`, or the reference when `self` is unavailable.
    pub(crate) fn usable(self) -> Kernel {
        if self.is_available() {
            self
        } else {
            Kernel::Reference
        }
    }
}

/// Why a pinned kernel cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelPinError {
    /// No kernel has that name (see [`Kernel::name`]).
    Unknown,
    /// The kernel does not run on this target or CPU.
    Unavailable(Kernel),
}

impl core::fmt::Display for KernelPinError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            KernelPinError::Unknown => {
                f.write_str("no such kernel (reference, avx2-fma, avx512-vnni, cortex-m-dsp)")
            }
            KernelPinError::Unavailable(k) => {
                write!(f, "kernel {} does not run on this CPU", k.name())
            }
        }
    }
}

/// `QuantizedActivation::dot` once lengths are known to match (`weights` and `x` hold `blocks` blocks) and the
/// kernel is available.
pub(crate) fn dot_unchecked(
    kernel: Kernel,
    dtype: DType,
    w: &[u8],
    x: &[u8],
    blocks: usize,
) -> f32 {
    if blocks == 0 {
        return 0.0;
    }
    match (kernel, dtype) {
        // The AVX-512 CPUs this runs on all have AVX2: the single-row product uses it.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        // SAFETY: `usable()` checked the CPU features; callers checked the lengths.
        (Kernel::Avx2Fma | Kernel::Avx512Vnni, DType::Q8_0) => unsafe {
            x86::dot_q8_0(w, x, blocks)
        },
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        // SAFETY: as above.
        (Kernel::Avx2Fma | Kernel::Avx512Vnni, DType::Q4_0) => unsafe {
            x86::dot_q4_0(w, x, blocks)
        },
        #[cfg(drivelm_cortex_m_dsp)]
        #[allow(unsafe_code)]
        // SAFETY: the target has DSP + FPv4; callers checked the lengths; blocks >= 1.
        (Kernel::CortexMDsp, DType::Q8_0) => unsafe { cortex_m::dot_q8_0(w, x, blocks) },
        #[cfg(drivelm_cortex_m_dsp)]
        #[allow(unsafe_code)]
        // SAFETY: as above.
        (Kernel::CortexMDsp, DType::Q4_0) => unsafe { cortex_m::dot_q4_0(w, x, blocks) },
        (_, DType::Q4_0) => reference::dot_q4_0(w, x),
        _ => reference::dot_q8_0(w, x),
    }
}

/// `out[r] = row_r . x` over `rows` rows (lengths checked by the caller, kernel usable).
pub(crate) fn matvec_unchecked(
    kernel: Kernel,
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    // Row offsets are gathered as i32: matrices must stay below 2 GiB for the fast path.
    #[cfg(target_arch = "x86_64")]
    if matches!(kernel, Kernel::Avx2Fma | Kernel::Avx512Vnni)
        && (1..=x86::MAX_PREPARED_BLOCKS).contains(&blocks)
        && out.len() >= rows
        && w.len() < i32::MAX as usize
    {
        #[allow(unsafe_code)]
        // SAFETY: `usable()` checked the CPU features; the caller checked the lengths.
        unsafe {
            x86::matvec(kernel == Kernel::Avx512Vnni, dtype, w, rows, x, blocks, out)
        };
        return;
    }
    let row_bytes = w.len() / rows.max(1);
    if row_bytes == 0 {
        return;
    }
    // The DSP path unpacks the activation once and reuses it for every row; the row loop
    // runs in assembly.
    #[cfg(drivelm_cortex_m_dsp)]
    if kernel == Kernel::CortexMDsp
        && (1..=cortex_m::MAX_PREPARED_BLOCKS).contains(&blocks)
        && out.len() >= rows
        && row_bytes == blocks * dtype.block_bytes()
        && x.len() >= blocks * q8_0::BLOCK_BYTES
    {
        let mut buf = core::mem::MaybeUninit::uninit();
        #[allow(unsafe_code)]
        // SAFETY: the target has DSP + FPv4; every length was checked above, rows >= 1
        // (row_bytes > 0 needs it).
        unsafe {
            let prepared = cortex_m::prepare(x, blocks, &mut buf);
            match dtype {
                DType::Q4_0 => cortex_m::matvec_q4_0_prepared(w, rows, &prepared, blocks, out),
                _ => cortex_m::matvec_q8_0_prepared(w, rows, &prepared, blocks, out),
            }
        }
        return;
    }
    for (o, row) in out.iter_mut().zip(w.chunks_exact(row_bytes)) {
        *o = dot_unchecked(kernel, dtype, row, x, blocks);
    }
}

/// `outs[t][r] = row_r . xs[t]` for two activations (lengths checked by the caller, kernel
/// usable): the prefill's batched product. The Cortex-M kernel unpacks each Q4_0 weight
/// block once for both; elsewhere it is two products. Each output has the bits of
/// [`matvec_unchecked`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn matvec2_unchecked(
    kernel: Kernel,
    dtype: DType,
    w: &[u8],
    rows: usize,
    xs: [&[u8]; 2],
    blocks: usize,
    outs: [&mut [f32]; 2],
) {
    let [x0, x1] = xs;
    let [out0, out1] = outs;
    #[cfg(drivelm_cortex_m_dsp)]
    if kernel == Kernel::CortexMDsp
        && dtype == DType::Q4_0
        && rows >= 1
        && (1..=cortex_m::MAX_PREPARED_BLOCKS).contains(&blocks)
        && out0.len() >= rows
        && out1.len() >= rows
        && w.len() >= rows * blocks * dtype.block_bytes()
        && x0.len() >= blocks * q8_0::BLOCK_BYTES
        && x1.len() >= blocks * q8_0::BLOCK_BYTES
    {
        let mut buf = core::mem::MaybeUninit::uninit();
        #[allow(unsafe_code)]
        // SAFETY: the target has DSP + FPv4; every length was checked above.
        unsafe {
            let prepared = cortex_m::prepare_pair(x0, x1, blocks, &mut buf);
            cortex_m::matvec_q4_0_pair(w, rows, &prepared, blocks, out0, out1);
        }
        return;
    }
    matvec_unchecked(kernel, dtype, w, rows, x0, blocks, out0);
    matvec_unchecked(kernel, dtype, w, rows, x1, blocks, out1);
}

/// The product of a packed matrix (see `packed`) with a quantized activation (lengths
/// checked by the caller, kernel usable): the AVX-512 VNNI or the AVX2 packed kernel where
/// it runs, else the portable loop over the packed layout. All give the reference's bits.
pub(crate) fn packed_matvec_unchecked(
    kernel: Kernel,
    dtype: DType,
    w: &[u8],
    rows: usize,
    x: &[u8],
    blocks: usize,
    out: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    if matches!(kernel, Kernel::Avx2Fma | Kernel::Avx512Vnni)
        && (1..=x86::MAX_PREPARED_BLOCKS).contains(&blocks)
        && out.len() >= rows
        && w.len()
            >= rows.div_ceil(super::layout::GROUP_ROWS) * blocks * super::layout::GROUP_BLOCK_BYTES
    {
        #[allow(unsafe_code)]
        // SAFETY: `usable()` checked the CPU features; the lengths were checked above and
        // by the caller.
        unsafe {
            if kernel == Kernel::Avx512Vnni {
                x86::packed_matvec_avx512(dtype, w, rows, x, blocks, out)
            } else {
                x86::packed_matvec_avx2(dtype, w, rows, x, blocks, out)
            }
        };
        return;
    }
    // (x86-64 alone has packed fast paths; elsewhere the kernel choice changes nothing.)
    let _ = kernel;
    reference::packed_matvec(dtype, w, rows, x, blocks, out);
}

/// Quantizes an activation (a whole number of blocks, `out` sized to match) to Q8_0 with
/// the fastest exact implementation here.
pub(crate) fn quantize_activation_into(x: &[f32], out: &mut [u8]) -> Result<(), QuantError> {
    #[cfg(target_arch = "x86_64")]
    if x86::avx2_available() {
        let blocks = super::blocks_of(x.len())?;
        super::expect_len(out.len(), blocks * q8_0::BLOCK_BYTES)?;
        #[allow(unsafe_code)]
        // SAFETY: AVX2 is present; both lengths were checked above.
        unsafe {
            x86::quantize_q8_0(x, out, blocks)
        };
        return Ok(());
    }
    q8_0::quantize_into(x, out)
}
