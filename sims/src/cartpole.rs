//! Continuous Cart-Pole (specs/cart_pole.md): Gymnasium's CartPole-v1
//! physics in float64 with its exact operation order, force = 10 N * a,
//! plus its HAL handles and the LQR teacher.

use crate::feedback::{FeedbackModel, FeedbackSettings};
use core::cell::RefCell;
use dcoach_hw::{
    Actuator, CorrectionInput, EpisodeEnd, EpisodeMonitor, ErrorType, Instant, Stamp, StateSensor,
    StepOutcome, TeacherSignals,
};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// The paper's control rate for Cart-Pole, ticks per second.
pub const CART_POLE_HZ: f64 = 22.5;

/// Physical constants and episode limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartPoleParams {
    /// Gravity, m/s².
    pub gravity: f64,
    /// Cart mass, kg.
    pub masscart: f64,
    /// Pole mass, kg.
    pub masspole: f64,
    /// Half the pole length, m.
    pub length: f64,
    /// Force at |a| = 1, N.
    pub force_mag: f64,
    /// Integration step, s.
    pub tau: f64,
    /// Failure angle, rad.
    pub theta_threshold: f64,
    /// Failure position, m.
    pub x_threshold: f64,
    /// Step limit of an episode (truncation).
    pub max_steps: u32,
    /// Reset draws each state variable from U(-bound, bound).
    pub reset_bound: f64,
}

impl Default for CartPoleParams {
    /// The authors' final configuration: 10 N, 12°, 2.4 m, 500 steps.
    fn default() -> Self {
        CartPoleParams {
            gravity: 9.8,
            masscart: 1.0,
            masspole: 0.1,
            length: 0.5,
            force_mag: 10.0,
            tau: 0.02,
            theta_threshold: 12.0 * 2.0 * core::f64::consts::PI / 360.0,
            x_threshold: 2.4,
            max_steps: 500,
            reset_bound: 0.05,
        }
    }
}

/// Cart-Pole state (x m, x' m/s, theta rad, theta' rad/s).
pub type State = [f64; 4];

/// The Cart-Pole world.
#[derive(Debug, Clone)]
pub struct CartPole {
    /// Constants and limits.
    pub params: CartPoleParams,
    /// Current state.
    pub state: State,
    /// State before the last step (where the last action was computed).
    pub prev_state: State,
    /// Steps in the current episode.
    pub steps: u32,
    /// Outcome of the last step.
    pub last: StepOutcome,
    /// Readings handed out (the sensor's sequence number).
    pub sequence: u32,
    /// Episodes started.
    pub episodes: u32,
    rng: Pcg64Mcg,
}

impl CartPole {
    /// A world whose episode starts are drawn from `seed`; starts the first episode.
    pub fn new(params: CartPoleParams, seed: u64) -> Self {
        let mut w = CartPole {
            params,
            state: [0.0; 4],
            prev_state: [0.0; 4],
            steps: 0,
            last: StepOutcome::default(),
            sequence: 0,
            episodes: 0,
            rng: Pcg64Mcg::seed_from_u64(seed ^ 0xCA27_901E_0000_0001),
        };
        w.reset();
        w
    }

    /// Starts a new episode from U(-bound, bound)⁴.
    pub fn reset(&mut self) {
        let b = self.params.reset_bound;
        for v in self.state.iter_mut() {
            *v = self.rng.random_range(-b..b);
        }
        self.prev_state = self.state;
        self.steps = 0;
        self.last = StepOutcome {
            reward: 0.0,
            end: None,
            progress: -1.0,
        };
        self.episodes += 1;
    }

    /// Starts an episode from a given state.
    pub fn reset_to(&mut self, state: State) {
        self.state = state;
        self.prev_state = state;
        self.steps = 0;
        self.last = StepOutcome {
            reward: 0.0,
            end: None,
            progress: -1.0,
        };
    }

    /// One explicit-Euler step with force `force` (N), Gymnasium's grouping.
    pub fn step_force(&mut self, force: f64) -> StepOutcome {
        let p = &self.params;
        let [x, x_dot, theta, theta_dot] = self.state;
        let polemass_length = p.masspole * p.length;
        let total_mass = p.masspole + p.masscart;
        let costheta = libm::cos(theta);
        let sintheta = libm::sin(theta);
        let temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass;
        let thetaacc = (p.gravity * sintheta - costheta * temp)
            / (p.length * (4.0 / 3.0 - p.masspole * (costheta * costheta) / total_mass));
        let xacc = temp - polemass_length * thetaacc * costheta / total_mass;
        self.prev_state = self.state;
        self.state = [
            x + p.tau * x_dot,
            x_dot + p.tau * xacc,
            theta + p.tau * theta_dot,
            theta_dot + p.tau * thetaacc,
        ];
        self.steps += 1;
        let [x, _, theta, _] = self.state;
        let failed = x < -p.x_threshold
            || x > p.x_threshold
            || theta < -p.theta_threshold
            || theta > p.theta_threshold;
        let end = if failed {
            Some(EpisodeEnd::Failed)
        } else if self.steps >= p.max_steps {
            Some(EpisodeEnd::TimeLimit)
        } else {
            None
        };
        self.last = StepOutcome {
            reward: 1.0,
            end,
            progress: -1.0,
        };
        self.last
    }

    /// One step with action `a` (force = force_mag * clip(a, -1, 1)).
    pub fn step(&mut self, a: f32) -> StepOutcome {
        let a = (a as f64).clamp(-1.0, 1.0);
        self.step_force(self.params.force_mag * a)
    }

    /// The observation: the state cast to float32.
    pub fn observation(&self) -> [f32; 4] {
        self.state.map(|v| v as f32)
    }
}

/// Continuous-time linearisation about upright: (A, B) for x' = A x + B F.
pub fn linearisation(p: &CartPoleParams) -> ([[f64; 4]; 4], [f64; 4]) {
    let m = p.masspole + p.masscart;
    let denom = p.length * (4.0 / 3.0 - p.masspole / m);
    // theta'' = (g*theta - F/M) / denom ; x'' = F/M - (mp*l/M) * theta''
    let th_th = p.gravity / denom;
    let th_f = -1.0 / (m * denom);
    let k = p.masspole * p.length / m;
    let x_th = -k * th_th;
    let x_f = 1.0 / m - k * th_f;
    let a = [
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, x_th, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, th_th, 0.0],
    ];
    (a, [0.0, x_f, 0.0, th_f])
}

/// Discrete LQR gain `K` (F = -K s) for the explicit-Euler model
/// `A_d = I + tau*A`, `B_d = tau*B`, by Riccati iteration.
pub fn lqr_gain(p: &CartPoleParams, q: [f64; 4], r: f64) -> [f64; 4] {
    type M = [[f64; 4]; 4];
    fn mul(x: &M, y: &M) -> M {
        core::array::from_fn(|i| core::array::from_fn(|j| (0..4).map(|l| x[i][l] * y[l][j]).sum()))
    }
    fn tr(x: &M) -> M {
        core::array::from_fn(|i| core::array::from_fn(|j| x[j][i]))
    }
    let (ac, bc) = linearisation(p);
    let a: M = core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            let eye = if i == j { 1.0 } else { 0.0 };
            eye + p.tau * ac[i][j]
        })
    });
    let b: [f64; 4] = bc.map(|v| v * p.tau);
    let qm: M = core::array::from_fn(|i| core::array::from_fn(|j| if i == j { q[i] } else { 0.0 }));
    let mut pm = qm;
    // A few thousand iterations converge far below f64 resolution.
    let mut k = [0.0; 4];
    for _ in 0..5_000 {
        // B'P (row) and B'PB (scalar)
        let bp: [f64; 4] = core::array::from_fn(|j| (0..4).map(|i| b[i] * pm[i][j]).sum());
        let bpb: f64 = (0..4).map(|j| bp[j] * b[j]).sum();
        // K = (R + B'PB)^-1 B'PA
        let bpa: [f64; 4] = core::array::from_fn(|j| (0..4).map(|i| bp[i] * a[i][j]).sum());
        k = bpa.map(|v| v / (r + bpb));
        // Joseph form, which keeps P symmetric and positive definite:
        // P = Q + K'RK + (A - BK)' P (A - BK)
        let acl: M = core::array::from_fn(|i| core::array::from_fn(|j| a[i][j] - b[i] * k[j]));
        let closed = mul(&tr(&acl), &mul(&pm, &acl));
        let mut next = closed;
        for i in 0..4 {
            for j in 0..4 {
                next[i][j] = qm[i][j] + r * k[i] * k[j] + closed[i][j];
            }
        }
        pm = next;
    }
    k
}

/// The privileged teacher policy: LQR on the true state, as a force fraction in [-1, 1].
#[derive(Debug, Clone, Copy)]
pub struct LqrController {
    /// Gain, N per state unit.
    pub k: [f64; 4],
    /// Force at |a| = 1, N.
    pub force_mag: f64,
}

impl LqrController {
    /// The default teacher: Q = diag(1, 1, 10, 1), R = 0.1 on the default params.
    pub fn new(p: &CartPoleParams) -> Self {
        LqrController {
            k: lqr_gain(p, [1.0, 1.0, 10.0, 1.0], 0.1),
            force_mag: p.force_mag,
        }
    }
    /// Action in [-1, 1] at state `s`.
    pub fn action(&self, s: &State) -> f32 {
        let f: f64 = -(0..4).map(|i| self.k[i] * s[i]).sum::<f64>();
        (f / self.force_mag).clamp(-1.0, 1.0) as f32
    }
}

/// Shared world for the HAL handles.
pub type SharedCartPole = RefCell<CartPole>;

/// The Cart-Pole state sensor (4 values: x, x', theta, theta').
pub struct CartPoleSensor<'a>(pub &'a SharedCartPole);
/// The Cart-Pole actuator (1 value: force fraction in [-1, 1]); each command is one env step.
pub struct CartPoleActuator<'a>(pub &'a SharedCartPole);
/// Episode bookkeeping of the Cart-Pole world.
pub struct CartPoleMonitor<'a>(pub &'a SharedCartPole);
/// The simulated teacher: LQR wrapped in the paper's feedback model.
pub struct CartPoleTeacher<'a> {
    world: &'a SharedCartPole,
    controller: LqrController,
    /// The feedback model (counts of corrections given).
    pub feedback: FeedbackModel,
    t: u64,
}

impl<'a> CartPoleTeacher<'a> {
    /// A teacher over `world` with feedback `settings`, seeded by `seed`.
    pub fn new(world: &'a SharedCartPole, settings: FeedbackSettings, seed: u64) -> Self {
        let controller = LqrController::new(&world.borrow().params);
        CartPoleTeacher {
            world,
            controller,
            feedback: FeedbackModel::new(settings, 1, seed),
            t: 0,
        }
    }

    /// The same teacher continuing a session at global step `t` (its
    /// feedback schedule `alpha * exp(-tau * t)` goes on from there).
    pub fn starting_at(mut self, t: u64) -> Self {
        self.t = t;
        self
    }
}

macro_rules! infallible {
    ($($t:ty),*) => {$(impl ErrorType for $t { type Error = core::convert::Infallible; })*};
}
infallible!(
    CartPoleSensor<'_>,
    CartPoleActuator<'_>,
    CartPoleMonitor<'_>,
    CartPoleTeacher<'_>
);

impl StateSensor for CartPoleSensor<'_> {
    fn dim(&self) -> usize {
        4
    }
    fn read_state(&mut self, out: &mut [f32]) -> Result<Stamp, Self::Error> {
        let mut w = self.0.borrow_mut();
        out[..4].copy_from_slice(&w.observation());
        w.sequence = w.sequence.wrapping_add(1);
        let time = Instant((w.steps as f64 * w.params.tau * 1e9) as u64);
        Ok(Stamp {
            time,
            sequence: w.sequence,
        })
    }
}

impl Actuator for CartPoleActuator<'_> {
    fn dim(&self) -> usize {
        1
    }
    fn command(&mut self, action: &[f32]) -> Result<(), Self::Error> {
        self.0.borrow_mut().step(action[0]);
        Ok(())
    }
    fn stop(&mut self) -> Result<(), Self::Error> {
        // The world cannot stand still: a stop is a step with zero force.
        self.0.borrow_mut().step(0.0);
        Ok(())
    }
}

impl EpisodeMonitor for CartPoleMonitor<'_> {
    fn outcome(&mut self) -> StepOutcome {
        self.0.borrow().last
    }
    fn reset(&mut self) -> Result<(), Self::Error> {
        self.0.borrow_mut().reset();
        Ok(())
    }
}

impl CorrectionInput for CartPoleTeacher<'_> {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Self::Error> {
        let s = self.world.borrow().prev_state;
        let teacher = [self.controller.action(&s)];
        self.feedback.correct(self.t, &teacher, &action[..1], out);
        self.t += 1;
        Ok(())
    }
}
