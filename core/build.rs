//! Tells the quantized kernels which Cortex-M fast path the target supports. ARM target
//! features are not exposed to `cfg` on stable Rust, so the target name decides:
//! `thumbv7em-*` has the DSP extension (SMLAD, SXTB16), `*eabihf` an FPv4 unit (VFMA,
//! VCVTB for f16).

fn main() {
    println!("cargo::rustc-check-cfg=cfg(drivelm_cortex_m_dsp)");
    println!("cargo::rerun-if-changed=build.rs");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumbv7em") && target.ends_with("eabihf") {
        println!("cargo::rustc-cfg=drivelm_cortex_m_dsp");
    }
}
