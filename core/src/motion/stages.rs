//! Where a plan's cost goes: a counter read between the planner's stages (the device's
//! instruction counter, a host's clock, or nothing), and the costs per stage.

/// A monotonic counter (instructions or cycles on a device, nanoseconds on a host).
pub trait Clock {
    /// Current count.
    fn now(&mut self) -> u64;
}

/// A clock that does not count: a plan without timing pays nothing for the readings.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn now(&mut self) -> u64 {
        0
    }
}

/// Costs of one plan (or a sum of plans) by stage, in the clock's unit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StageCosts {
    /// The conditioning tokens and SOT through the layers.
    pub prefill: u64,
    /// The decoded tokens fed back through the layers.
    pub decode: u64,
    /// The output heads: final norm, the axis's logits, the (locked) argmax.
    pub head: u64,
    /// The guard and the plan's behaviour.
    pub guard: u64,
}

impl StageCosts {
    /// The sum of the stages.
    pub fn total(&self) -> u64 {
        self.prefill + self.decode + self.head + self.guard
    }

    /// Adds another plan's costs.
    pub fn add(&mut self, o: &StageCosts) {
        self.prefill += o.prefill;
        self.decode += o.decode;
        self.head += o.head;
        self.guard += o.guard;
    }
}

/// Charges the time since the last reading to one stage.
pub(crate) struct Meter<'c, C: Clock> {
    clock: &'c mut C,
    last: u64,
    /// The costs so far.
    pub costs: StageCosts,
}

impl<'c, C: Clock> Meter<'c, C> {
    /// Starts at the clock's current count.
    pub fn start(clock: &'c mut C) -> Self {
        let last = clock.now();
        Meter {
            clock,
            last,
            costs: StageCosts::default(),
        }
    }

    /// Adds the time since the last reading to the stage `pick` selects.
    pub fn charge(&mut self, pick: impl FnOnce(&mut StageCosts) -> &mut u64) {
        let now = self.clock.now();
        *pick(&mut self.costs) += now.saturating_sub(self.last);
        self.last = now;
    }
}
