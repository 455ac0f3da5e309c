//! The lab, apart from the product (`publish = false`, not in the user's
//! docs). The programs are examples:
//! `cargo run --release -p dcoach-research --example car_racing_diag -- p.dcm`.
//! None of them teaches: teaching runs go through the real runtime,
//! `dcoach-robot --sim ...` and `dcoach experiment`. Notes: `research/notes/`.

pub mod ridge;
