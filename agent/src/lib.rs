//! The D-COACH agent: learning a neural-network policy from a teacher's
//! corrective feedback (Pérez-Dattari et al., ISER 2018).
//!
//! The core is `#![no_std]` without `alloc`: every array is sized by a const
//! generic or a preset constant, so the compiler sizes all memory. The `std`
//! feature adds the control-tick runtime, the real clock, sessions
//! (checkpoints, log, replay) and the files below them; `desk` adds the desk
//! runs of the simulated worlds. The `dcoach-robot` binary is the `robot/`
//! crate.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod buffer;
pub mod checkpoint;
pub mod duckie;
pub mod encoder;
pub mod frame;
pub mod gemm;
pub mod learner;
pub mod mapping;
pub mod math;
pub mod model;
pub mod motion;
pub mod nn;
pub mod optim;
pub mod preset;
pub mod rgb96;

#[cfg(feature = "std")]
pub mod alloc_count;
#[cfg(feature = "std")]
pub mod bench;
#[cfg(feature = "std")]
pub mod clock;
#[cfg(feature = "std")]
pub mod console;
#[cfg(feature = "desk")]
pub mod desk;
#[cfg(feature = "desk")]
pub mod experiment;
#[cfg(feature = "std")]
pub mod files;
#[cfg(feature = "std")]
pub mod gray_observer;
#[cfg(feature = "std")]
pub mod npy;
#[cfg(feature = "std")]
pub mod offload;
#[cfg(feature = "std")]
pub mod replay;
#[cfg(feature = "std")]
pub mod rgb96_observer;
#[cfg(feature = "std")]
pub mod rt;
#[cfg(feature = "std")]
pub mod runtime;
#[cfg(feature = "std")]
pub mod session;
#[cfg(feature = "std")]
pub mod session_log;

pub use buffer::{Correction, CorrectionBuffer};
pub use learner::{LearnReport, Learner, LearnerConfig, LearnerStats};
pub use mapping::FeedbackMapping;
pub use model::{ModelError, ModelKind, Shape};
pub use nn::Mlp;
pub use optim::{OptimizerConfig, OptimizerKind};
