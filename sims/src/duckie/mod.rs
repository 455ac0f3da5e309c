//! Duckie Racing on a desk: a Duckietown-like road loop (0.585 m tiles, white
//! edge lines, yellow dashed centre line, three layouts), a differential-drive
//! robot moved by the hardware layer's kinematics, a perspective camera
//! rendering a fixed grayscale frame at the camera rate, the episode rules of
//! the paper's two tasks (track fraction as the metric), HAL handles and the
//! lane-following simulated teacher.

pub mod camera;
pub mod explore;
pub mod hal;
pub mod teacher;
pub mod track;
pub mod world;

pub use camera::{CameraModel, Renderer};
pub use hal::{actuator, DuckieActuator, DuckieCamera, DuckieMonitor, DuckieTeacher, DuckieWheels};
pub use teacher::LaneFollower;
pub use track::{Track, LAYOUTS};
pub use world::{DuckieConfig, DuckieTask, DuckieWorld, Pose, DUCKIE_HZ, EPISODE_SECONDS};
