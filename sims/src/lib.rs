//! Simulated worlds for D-COACH, their HAL implementations and simulated teachers.
#![deny(missing_docs)]

/// A HAL handle on a simulated world shared in a `RefCell`: the struct
/// (one borrow per call), its `new` and an infallible `ErrorType`, so each
/// world's handles only say what they do.
macro_rules! world_handle {
    ($(#[$doc:meta])* $name:ident on $world:ty, $new:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub struct $name<'a> {
            world: &'a core::cell::RefCell<$world>,
        }

        impl<'a> $name<'a> {
            #[doc = $new]
            pub fn new(world: &'a core::cell::RefCell<$world>) -> Self {
                $name { world }
            }
        }

        impl dcoach_hw::ErrorType for $name<'_> {
            type Error = core::convert::Infallible;
        }
    };
}

pub mod car_racing;
pub mod cartpole;
pub mod clock;
pub mod duckie;
pub mod feedback;
pub mod world;

pub use clock::SimClock;
pub use feedback::{FeedbackModel, FeedbackSettings, MAX_DIMS};
pub use world::World;
