//! Car Racing: Gymnasium `CarRacing-v3`'s tracks, rules, car and state pixels,
//! re-implemented in Rust (spec `car_racing.md`), plus its HAL handles and a
//! privileged path-following teacher.
//!
//! Units: metres, seconds, radians; one env step is 0.02 s of physics.

pub mod numpy_rng;
pub mod track;

pub use numpy_rng::Pcg64;
pub use track::{Track, TrackPoint};
pub mod car;
pub mod geom;
pub mod hal;
pub mod render;
pub mod world;

pub use car::Car;
pub use world::{CarRacing, CarRacingConfig, EndReason, Step, CAR_RACING_HZ};
pub mod teacher;
pub use hal::{
    CarRacingActuator, CarRacingCamera, CarRacingMonitor, CarRacingPrivileged, CarRacingTeacher,
};
pub use teacher::{
    check_gas_gain, check_horizon_max, check_lateral_accel, evaluate_teacher, PathFollower,
    PursuitParams,
};
pub use world::episode_seed;
