//! Simulated worlds for D-COACH, their HAL implementations and simulated teachers.
#![deny(missing_docs)]

pub mod feedback;

pub use feedback::{FeedbackModel, FeedbackSettings};
