//! The report lines every self-test prints, identical on the device and the host.

use core::fmt::{self, Write};
use drivelm_core::workload::kernels::KernelSummary;
use drivelm_core::workload::motion::MotionSummary;
use drivelm_core::workload::{Stage, WorkloadSummary};

/// What the clock of a run counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CountUnit {
    /// Executed instructions (the device under `qemu -icount shift=0`).
    Instructions,
    /// Wall-clock nanoseconds (the host-simulated target).
    Nanoseconds,
}

impl CountUnit {
    /// Name used in report lines.
    pub const fn name(self) -> &'static str {
        match self {
            CountUnit::Instructions => "instructions",
            CountUnit::Nanoseconds => "ns",
        }
    }
}

/// Writes the foundation workload's lines: the digest line (platform independent) and the
/// cost line (per trajectory, per stage, in `unit`).
pub fn write_foundation<W: Write>(
    w: &mut W,
    s: &WorkloadSummary,
    unit: CountUnit,
    counts_per_unit: u64,
) -> fmt::Result {
    writeln!(
        w,
        "foundation: cases={} digest={:#010x} collisions={} clamped={} parse_failures={}",
        s.cases, s.digest, s.collisions, s.clamped, s.parse_failures
    )?;
    let cases = u64::from(s.cases.max(1));
    let per_case = |c: u64| c.saturating_mul(counts_per_unit) / cases;
    let total: u64 = s.stage_counts.iter().sum();
    write!(
        w,
        "foundation.per_trajectory unit={} total={}",
        unit.name(),
        per_case(total)
    )?;
    for stage in Stage::ALL {
        let c = s.stage_counts.get(stage as usize).copied().unwrap_or(0);
        write!(w, " {}={}", stage.name(), per_case(c))?;
    }
    writeln!(w)
}

/// Writes the kernel workload's lines: the digest line (platform independent) and the cost
/// per multiply-accumulate of each timed shape, fastest kernel and reference, in hundredths.
pub fn write_kernels<W: Write>(
    w: &mut W,
    s: &KernelSummary,
    unit: CountUnit,
    counts_per_unit: u64,
) -> fmt::Result {
    writeln!(
        w,
        "kernels: matvecs={} digest={:#010x} mismatches={}",
        s.matvecs, s.digest, s.mismatches
    )?;
    write!(
        w,
        "kernels.per_mac unit={} kernel={}",
        unit.name(),
        s.kernel.name()
    )?;
    for t in &s.timings {
        let per_mac =
            |c: u64| c.saturating_mul(counts_per_unit).saturating_mul(100) / t.macs().max(1);
        let (best, reference) = (per_mac(t.best), per_mac(t.reference));
        write!(
            w,
            " {}_{}x{}={}.{:02}/ref={}.{:02}",
            t.dtype.name(),
            t.rows,
            t.cols,
            best / 100,
            best % 100,
            reference / 100,
            reference % 100
        )?;
    }
    writeln!(w)
}

/// Writes the motion workload's digest line (platform independent; the budget line, which
/// depends on the target, is the binary's own).
pub fn write_motion<W: Write>(w: &mut W, s: &MotionSummary) -> fmt::Result {
    writeln!(
        w,
        "motion: requests={} digest={:#010x} interventions={} mismatches={}",
        s.requests, s.digest, s.interventions, s.mismatches
    )
}

/// The per-trajectory cost of each planning stage of a motion run, counts scaled by
/// `scale` into `unit`: prefill, decode layers, heads, guard, and the rest (request
/// validation, prefix and arena set-up).
pub fn write_stages<W: Write>(w: &mut W, s: &MotionSummary, scale: u64, unit: &str) -> fmt::Result {
    let n = u64::from(s.requests.max(1));
    let per = |v: u64| v * scale / n;
    let st = &s.stages;
    writeln!(
        w,
        "motion.stages unit={unit} prefill={} decode={} head={} guard={} other={}",
        per(st.prefill),
        per(st.decode),
        per(st.head),
        per(st.guard),
        per(s.counts.saturating_sub(st.total()))
    )
}
