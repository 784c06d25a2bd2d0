//! The core runtime's planner on the host: the container's model, its matrices repacked
//! once into host memory when this CPU's kernel reads the packed layout faster (x86-64), so
//! that every host path (the agent's M stage, `eval-motion`, the benches) plans the same
//! way. The outputs are bit-identical to planning from the container's bytes in place, as
//! the firmware does.

use anyhow::{anyhow, Result};
use drivelm_core::container::Container;
use drivelm_core::motion::{MotionModel, MotionPlanner};
use drivelm_core::quant::Kernel;

/// The planner over `container` with `kernel`; `pack` receives the repacked matrices (and
/// must live as long as the planner) when the kernel prefers them.
pub fn planner<'a>(
    container: &'a [u8],
    kernel: Kernel,
    pack: &'a mut Vec<u8>,
) -> Result<MotionPlanner<'a>> {
    let c = Container::parse(container).map_err(|e| anyhow!("{e}"))?;
    let model = MotionModel::from_container(&c)
        .map_err(|e| anyhow!("{e}"))?
        .with_kernel(kernel);
    if !(kernel.is_available() && kernel.prefers_packed()) {
        return Ok(MotionPlanner::new(model));
    }
    pack.clear();
    pack.resize(model.packed_bytes(), 0);
    let packed = model.pack_into(pack).map_err(|e| anyhow!("{e}"))?;
    Ok(MotionPlanner::new(packed))
}
