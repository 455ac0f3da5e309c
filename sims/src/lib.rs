//! Simulated worlds for D-COACH, their HAL implementations and simulated teachers.
#![deny(missing_docs)]

pub mod car_racing;
pub mod cartpole;
pub mod clock;
pub mod duckie;
pub mod feedback;
pub mod world;

pub use clock::SimClock;
pub use feedback::{FeedbackModel, FeedbackSettings, MAX_DIMS};
pub use world::World;
