//! The D-COACH agent.
#![cfg_attr(not(feature = "std"), no_std)]
