//! HAL handles for the Car Racing world: camera, actuator, episode monitor,
//! privileged state sensor and the simulated teacher's correction input.
//!
//! The world lives in a [`RefCell`]; each handle borrows it for one call, so
//! the agent's runtime can hold all of them at once. One
//! [`Actuator::command`] is one env step (0.02 s of physics); the paper paces
//! steps at [`CAR_RACING_HZ`](super::world::CAR_RACING_HZ), which is what the
//! frame stamps count in.

use super::render::{STATE_H, STATE_W};
use super::teacher::{PathFollower, PursuitParams};
use super::world::{CarRacing, EndReason, CAR_RACING_HZ};
use crate::feedback::{FeedbackModel, FeedbackSettings};
use core::cell::RefCell;
use core::convert::Infallible;
use dcoach_hw::{
    Actuator, Camera, CorrectionInput, EpisodeEnd, EpisodeMonitor, ErrorType, FrameFormat, Instant,
    PixelFormat, Stamp, StateSensor, StepOutcome, TeacherSignals,
};

/// Action dimensions: steer [-1, 1], gas [0, 1], brake [0, 1].
pub const ACTION_DIM: usize = 3;
/// Lower bounds of the action, per dimension.
pub const ACTION_LOW: [f32; 3] = [-1.0, 0.0, 0.0];
/// Upper bounds of the action, per dimension.
pub const ACTION_HIGH: [f32; 3] = [1.0, 1.0, 1.0];
/// The observation format: 96×96 RGB.
pub const FRAME_FORMAT: FrameFormat = FrameFormat {
    width: STATE_W as u16,
    height: STATE_H as u16,
    pixel: PixelFormat::Rgb8,
};

/// Simulated time of tick `n` at the paper's pacing.
fn tick_time(n: u64) -> Instant {
    Instant((n as f64 * 1e9 / CAR_RACING_HZ) as u64)
}

world_handle! {
    /// Camera: yields the observation of the world's current state (rendered by
    /// each step; with `CarRacingConfig::render` off it renders on capture).
    CarRacingCamera on CarRacing, "A camera on `world`."
}

impl Camera for CarRacingCamera<'_> {
    fn format(&self) -> FrameFormat {
        FRAME_FORMAT
    }
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, Infallible> {
        let mut w = self.world.borrow_mut();
        if !w.config.render {
            w.render();
        }
        let f = w.frame();
        out[..f.len()].copy_from_slice(f);
        Ok(Stamp {
            time: tick_time(w.total_steps),
            sequence: w.frame_sequence(),
        })
    }
}

world_handle! {
    /// Actuator: (steer, gas, brake); each command runs one env step.
    CarRacingActuator on CarRacing, "An actuator on `world`."
}

impl Actuator for CarRacingActuator<'_> {
    fn dim(&self) -> usize {
        ACTION_DIM
    }
    fn command(&mut self, action: &[f32]) -> Result<(), Infallible> {
        let mut a = [0.0f32; 3];
        for (d, o) in a.iter_mut().enumerate() {
            let v = action.get(d).copied().unwrap_or(0.0);
            *o = if v.is_nan() { 0.0 } else { v };
        }
        self.world.borrow_mut().step(a);
        Ok(())
    }
    /// Zero controls at once (steer target 0, no gas, no brake) without
    /// advancing the simulation; the next command overrides them.
    fn stop(&mut self) -> Result<(), Infallible> {
        self.world.borrow_mut().car.apply_controls(0.0, 0.0, 0.0);
        Ok(())
    }
}

world_handle! {
    /// Episode monitor: the last step's outcome; `reset` starts the next track of
    /// the run's deterministic seed sequence.
    CarRacingMonitor on CarRacing, "A monitor on `world`."
}

/// The HAL's end reason for a world end reason.
pub fn hal_end(e: EndReason) -> EpisodeEnd {
    match e {
        EndReason::LapFinished => EpisodeEnd::Completed,
        EndReason::OutOfPlayfield | EndReason::NoProgress => EpisodeEnd::Failed,
        EndReason::TimeLimit => EpisodeEnd::TimeLimit,
    }
}

impl EpisodeMonitor for CarRacingMonitor<'_> {
    fn outcome(&mut self) -> StepOutcome {
        let w = self.world.borrow();
        StepOutcome {
            reward: w.last.reward,
            end: w.last.end.map(hal_end),
            progress: w.visited_count as f64 / w.n_tiles().max(1) as f64,
        }
    }
    fn reset(&mut self) -> Result<(), Infallible> {
        self.world.borrow_mut().next_episode();
        Ok(())
    }
}

/// Privileged state for teachers and metrics, as a state vector of
/// [`PRIVILEGED_DIM`] values: hull x (m), hull y (m), hull angle (rad),
/// velocity x, y (m/s), angular velocity (rad/s), speed (m/s), fraction of
/// tiles visited, nearest centreline index.
#[derive(Debug, Clone, Copy)]
pub struct CarRacingPrivileged<'a> {
    world: &'a RefCell<CarRacing>,
}

/// Values written by [`CarRacingPrivileged`].
pub const PRIVILEGED_DIM: usize = 9;

impl<'a> CarRacingPrivileged<'a> {
    /// A privileged sensor on `world`.
    pub fn new(world: &'a RefCell<CarRacing>) -> Self {
        CarRacingPrivileged { world }
    }
}

impl ErrorType for CarRacingPrivileged<'_> {
    type Error = Infallible;
}

impl StateSensor for CarRacingPrivileged<'_> {
    fn dim(&self) -> usize {
        PRIVILEGED_DIM
    }
    fn read_state(&mut self, out: &mut [f32]) -> Result<Stamp, Infallible> {
        let w = self.world.borrow();
        let p = w.car.position();
        let mut f = PathFollower::new(PursuitParams::default());
        let idx = f.nearest(&w.track, p);
        let v = [
            p[0],
            p[1],
            w.car.angle,
            w.car.vel[0],
            w.car.vel[1],
            w.car.omega,
            w.car.speed(),
            w.visited_count as f64 / w.n_tiles().max(1) as f64,
            idx as f64,
        ];
        for (o, x) in out.iter_mut().zip(v) {
            *o = x as f32;
        }
        Ok(Stamp {
            time: tick_time(w.total_steps),
            sequence: w.total_steps as u32,
        })
    }
}

/// The simulated teacher: the path follower's action at the state where the
/// agent chose its action, turned into decoupled corrections by the paper's
/// feedback model (global step count t).
#[derive(Debug, Clone)]
pub struct CarRacingTeacher<'a> {
    world: &'a RefCell<CarRacing>,
    /// The privileged controller.
    pub follower: PathFollower,
    /// The feedback model.
    pub model: FeedbackModel,
    /// Global control steps seen so far.
    pub t: u64,
    episode_seen: (u64, u64),
    /// The teacher's action at the last poll.
    pub last_teacher_action: [f32; 3],
}

impl<'a> CarRacingTeacher<'a> {
    /// A teacher on `world`: the path follower with `params`, feedback
    /// `settings` and its own `seed`.
    pub fn new(
        world: &'a RefCell<CarRacing>,
        params: PursuitParams,
        settings: FeedbackSettings,
        seed: u64,
    ) -> Self {
        CarRacingTeacher {
            world,
            follower: PathFollower::new(params),
            model: FeedbackModel::new(settings, ACTION_DIM, seed),
            t: 0,
            episode_seen: (u64::MAX, u64::MAX),
            last_teacher_action: [0.0; 3],
        }
    }
}

impl ErrorType for CarRacingTeacher<'_> {
    type Error = Infallible;
}

impl CorrectionInput for CarRacingTeacher<'_> {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Infallible> {
        let w = self.world.borrow();
        let key = (w.episode, w.seed);
        if key != self.episode_seen {
            self.follower.reset();
            self.episode_seen = key;
        }
        let teacher = self.follower.action(&w.track, &w.car_before);
        drop(w);
        self.last_teacher_action = teacher;
        let mut agent = [0.0f32; 3];
        for (a, v) in agent.iter_mut().zip(action) {
            *a = *v;
        }
        out.events = dcoach_hw::ControlEvents::NONE;
        self.model.correct(self.t, &teacher, &agent, out);
        self.t += 1;
        Ok(())
    }
}
