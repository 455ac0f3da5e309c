//! HAL handles for the Duckie world: camera (Gray8), wheel motors (behind the
//! hardware layer's [`DuckieDrive`] and kinematics, exactly as on the robot),
//! episode monitor and the simulated teacher's correction input.
//!
//! The world lives in a [`RefCell`]; each handle borrows it for one call. One
//! wheel command (or stop) is one step of the world.

use super::teacher::LaneFollower;
use super::world::{DuckieWorld, Pose};
use crate::feedback::{FeedbackModel, FeedbackSettings};
use core::cell::RefCell;
use core::convert::Infallible;
use dcoach_hw::{
    Camera, ControlEvents, CorrectionInput, DuckieDrive, EpisodeMonitor, ErrorType, FrameFormat,
    Instant, Kinematics, PixelFormat, Stamp, StepOutcome, TeacherSignals, WheelMotors,
};

/// Action dimensions: velocity fraction, steering (+ = left), each in [-1, 1].
pub const ACTION_DIM: usize = 2;
/// Lower action bounds.
pub const ACTION_LOW: [f32; 2] = [-1.0, -1.0];
/// Upper action bounds.
pub const ACTION_HIGH: [f32; 2] = [1.0, 1.0];

world_handle! {
    /// The simulated camera: renders the current pose into the caller's buffer.
    DuckieCamera on DuckieWorld, "A camera on `world`."
}

impl Camera for DuckieCamera<'_> {
    fn format(&self) -> FrameFormat {
        let m = self.world.borrow().renderer().model().to_owned();
        FrameFormat {
            width: m.width,
            height: m.height_px,
            pixel: PixelFormat::Gray8,
        }
    }
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, Infallible> {
        let mut w = self.world.borrow_mut();
        w.render(out);
        Ok(Stamp {
            time: Instant((w.total_steps as f64 * 1e9 / w.cfg.rate_hz) as u64),
            sequence: w.frame_sequence,
        })
    }
}

world_handle! {
    /// The simulated wheel motors: each command is one world step.
    DuckieWheels on DuckieWorld, "Motors of `world`."
}

impl WheelMotors for DuckieWheels<'_> {
    fn set_wheels(&mut self, left: f32, right: f32) -> Result<(), Infallible> {
        self.world.borrow_mut().step_wheels(left, right);
        Ok(())
    }
    /// Released motors: the robot stands for one step.
    fn release(&mut self) -> Result<(), Infallible> {
        self.world.borrow_mut().step_wheels(0.0, 0.0);
        Ok(())
    }
}

/// The Duckie actuator on the simulator: the robot's own [`DuckieDrive`]
/// (action → kinematics → wheels) over the simulated motors.
pub type DuckieActuator<'a> = DuckieDrive<DuckieWheels<'a>>;

/// The actuator of `world` with the *assumed* calibration `kinematics`.
pub fn actuator(world: &RefCell<DuckieWorld>, kinematics: Kinematics) -> DuckieActuator<'_> {
    DuckieDrive::new(DuckieWheels::new(world), kinematics)
}

world_handle! {
    /// Episode monitor: the last step's outcome (`progress` = track fraction).
    DuckieMonitor on DuckieWorld, "A monitor on `world`."
}

impl EpisodeMonitor for DuckieMonitor<'_> {
    fn outcome(&mut self) -> StepOutcome {
        self.world.borrow().last
    }
    fn reset(&mut self) -> Result<(), Infallible> {
        self.world.borrow_mut().reset();
        Ok(())
    }
}

/// The simulated teacher: the lane follower's action at the pose the agent's
/// action was computed from, turned into decoupled corrections (signals
/// 0/1 velocity +/-, 2/3 steering +/-, as the gamepad's default mapping) by
/// the paper's feedback model.
#[derive(Debug, Clone)]
pub struct DuckieTeacher<'a> {
    world: &'a RefCell<DuckieWorld>,
    /// The privileged controller.
    pub follower: LaneFollower,
    /// Kinematics for the action scaling (v_max, omega_max).
    pub kinematics: Kinematics,
    /// The feedback model (counts of corrections given).
    pub feedback: FeedbackModel,
    /// Global control steps seen.
    pub t: u64,
    /// The teacher's action at the last poll.
    pub last_teacher_action: [f32; 2],
}

impl<'a> DuckieTeacher<'a> {
    /// A teacher on `world` with feedback `settings`, seeded by `seed`.
    pub fn new(
        world: &'a RefCell<DuckieWorld>,
        kinematics: Kinematics,
        settings: FeedbackSettings,
        seed: u64,
    ) -> Self {
        DuckieTeacher {
            world,
            follower: LaneFollower::default(),
            kinematics,
            feedback: FeedbackModel::new(settings, ACTION_DIM, seed),
            t: 0,
            last_teacher_action: [0.0; 2],
        }
    }

    /// The teacher's action at the world's previous pose.
    pub fn teacher_action(&self) -> [f32; 2] {
        let w = self.world.borrow();
        let pose: Pose = w.prev_pose;
        self.follower
            .action(w.track(), &pose, w.prev_s, &self.kinematics)
    }
}

impl ErrorType for DuckieTeacher<'_> {
    type Error = Infallible;
}

impl CorrectionInput for DuckieTeacher<'_> {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Infallible> {
        let teacher = self.teacher_action();
        self.last_teacher_action = teacher;
        let agent = [
            action.first().copied().unwrap_or(0.0),
            action.get(1).copied().unwrap_or(0.0),
        ];
        out.events = ControlEvents::NONE;
        self.feedback.correct(self.t, &teacher, &agent, out);
        self.t += 1;
        Ok(())
    }
}
