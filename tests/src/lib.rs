//! Shared helpers for the end-to-end tests.

use dcoach_agent::duckie as preset;
use dcoach_agent::runtime::{LearnerHook, TickEnd};

/// A hook on the Duckie preset's learner that calls `f` at the end of every
/// tick with where the session stands (a fault injected inside the tick:
/// a panic, a slow step).
pub struct AtTickEnd<F: FnMut(&TickEnd)>(pub F);

impl<F: FnMut(&TickEnd)>
    LearnerHook<{ preset::S }, { preset::H1 }, { preset::H2 }, { preset::A }, { preset::K }, 0>
    for AtTickEnd<F>
{
    fn after_tick(
        &mut self,
        end: &TickEnd,
        _: &preset::Learner,
        _: Option<
            &mut dcoach_agent::offload::Offload<
                { preset::S },
                { preset::H1 },
                { preset::H2 },
                { preset::A },
                0,
            >,
        >,
    ) {
        (self.0)(end)
    }
}
