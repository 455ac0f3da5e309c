//! Simulated worlds for D-COACH, their HAL implementations and simulated teachers.
#![deny(missing_docs)]
