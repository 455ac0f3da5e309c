//! Faults injected through the HAL traits (`dcoach_hw::fault`) on the Duckie
//! simulator's camera, drive and teacher, through the product's observer and
//! tick loop; each documented reaction (docs/safety.md) is asserted. A full
//! disk is in agent/tests/saving_fails.rs and robot/tests/full_disk.rs.

use dcoach_agent::duckie as preset;
use dcoach_agent::gray_observer::{Features, GrayObserver};
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::runtime::{self, Hal, RunConfig, TickEnd, TickRecord, TickSink};
use dcoach_hw::fault::{
    ActuatorFault, CameraFault, FaultyActuator, FaultyCamera, FaultyInput, InputFault, Schedule,
};
use dcoach_hw::{
    Actuator, ControlEvents, CorrectionInput, ErrorKind, ErrorType, Kinematics, TeacherSignals,
};
use dcoach_sims::duckie::{
    self, DuckieCamera, DuckieConfig, DuckieMonitor, DuckieTeacher, DuckieWorld,
};
use dcoach_sims::{FeedbackSettings, SimClock};
use std::cell::RefCell;

/// One tick as the loop recorded it.
#[derive(Debug, Clone, Copy)]
struct Tick {
    held: bool,
    sense_failed: bool,
    learned: bool,
    corrected: bool,
    action: [f32; 2],
    wheels_after: (f32, f32),
}

/// Records each tick and the wheels the world has after it.
struct Rec<'a> {
    world: &'a RefCell<DuckieWorld>,
    ticks: Vec<Tick>,
}
impl TickSink for Rec<'_> {
    fn record(&mut self, r: &TickRecord<'_>) {
        self.ticks.push(Tick {
            held: r.estopped,
            sense_failed: r.sense_failed,
            learned: r.learn.updates > 0 || r.learn.corrected,
            corrected: r.learn.corrected,
            action: [r.action[0], r.action[1]],
            wheels_after: self.world.borrow().wheels,
        });
    }
}

/// The simulated teacher, plus START at `start_at`.
struct Teacher<'a> {
    inner: DuckieTeacher<'a>,
    start_at: Option<u64>,
    t: u64,
}
impl ErrorType for Teacher<'_> {
    type Error = core::convert::Infallible;
}
impl CorrectionInput for Teacher<'_> {
    fn poll(&mut self, a: &[f32], out: &mut TeacherSignals) -> Result<(), Self::Error> {
        self.inner.poll(a, out)?;
        if Some(self.t) == self.start_at {
            out.events.insert(ControlEvents::START);
        }
        self.t += 1;
        Ok(())
    }
}

fn light() -> dcoach_agent::LearnerConfig {
    let mut c = preset::config();
    c.batch_size = 4;
    c
}

struct Faults {
    camera: Schedule<CameraFault>,
    drive: Schedule<ActuatorFault>,
    input: Schedule<InputFault>,
    start_at: Option<u64>,
}

impl Default for Faults {
    fn default() -> Self {
        Faults {
            camera: Schedule::new(),
            drive: Schedule::new(),
            input: Schedule::new(),
            start_at: None,
        }
    }
}

/// `ticks` ticks of the Duckie world with `faults`; the ticks and the report.
fn run(seed: u64, ticks: u64, faults: Faults) -> (Vec<Tick>, runtime::RunReport) {
    let mut out = None;
    std::thread::scope(|s| {
        let h = std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn_scoped(s, || {
                let w = RefCell::new(DuckieWorld::new(DuckieConfig::default(), seed));
                let kin = Kinematics::DUCKIETOWN_DEFAULT;
                let mut learner = Box::new(preset::Learner::new(light(), seed));
                let camera = FaultyCamera::new(DuckieCamera::new(&w), faults.camera);
                let mut hal = Hal {
                    observer: GrayObserver::new(camera, Features::Pooled).unwrap(),
                    actuator: FaultyActuator::new(duckie::actuator(&w, kin), faults.drive),
                    input: FaultyInput::new(
                        Teacher {
                            inner: DuckieTeacher::new(&w, kin, FeedbackSettings::DUCKIE, seed),
                            start_at: faults.start_at,
                            t: 0,
                        },
                        faults.input,
                    ),
                    monitor: DuckieMonitor::new(&w),
                    clock: SimClock::new(),
                };
                let cfg = RunConfig {
                    rate_hz: dcoach_sims::World::Duckie.tick_rate_hz(),
                    max_ticks: Some(ticks),
                    mapping: FeedbackMapping::decoupled(2),
                    learning: true,
                    episode_capacity: 1000,
                };
                let mut rec = Rec {
                    world: &w,
                    ticks: Vec::with_capacity(ticks as usize),
                };
                let r = runtime::run(&mut learner, &mut hal, &cfg, &mut rec);
                (rec.ticks, r)
            })
            .unwrap();
        out = Some(h.join().unwrap());
    });
    out.unwrap()
}

/// Ticks `a..=b` (0-based) are stopped within the tick and learn nothing;
/// the ticks before and after drive.
fn stopped_during(t: &[Tick], a: usize, b: usize, what: &str) {
    for (i, k) in t.iter().enumerate() {
        if (a..=b).contains(&i) {
            assert_eq!(
                k.wheels_after,
                (0.0, 0.0),
                "{what}: tick {i} left the wheels turning"
            );
            assert!(!k.learned, "{what}: tick {i} learned");
        } else if i + 1 < a || i > b + 1 {
            assert_ne!(k.action, [0.0, 0.0], "{what}: tick {i} should drive");
        }
    }
}

#[test]
fn camera_errors_timeouts_and_short_frames_stop_the_motors_in_their_tick() {
    for fault in [
        CameraFault::Error(ErrorKind::Timeout),
        CameraFault::Error(ErrorKind::Disconnected),
        CameraFault::Short,
    ] {
        let (t, r) = run(
            1,
            260,
            Faults {
                camera: Schedule::new().during(101, 130, fault),
                ..Faults::default()
            },
        );
        assert_eq!(r.sense_failures, 30, "{fault:?}");
        assert!(t[100..130].iter().all(|k| k.sense_failed), "{fault:?}");
        stopped_during(&t, 100, 129, &format!("{fault:?}"));
        // Teaching resumes with the frames.
        assert!(t[131..].iter().any(|k| k.learned), "{fault:?}");
    }
}

#[test]
fn a_garbage_frame_is_driven_on_within_the_action_limits() {
    let (t, r) = run(
        2,
        200,
        Faults {
            camera: Schedule::new().during(60, 90, CameraFault::Garbage),
            ..Faults::default()
        },
    );
    // A frame that arrives is used (no way to tell noise from a scene), but
    // the action it gives stays a bounded command.
    assert_eq!(r.sense_failures, 0);
    for k in &t[59..90] {
        assert!(
            k.action.iter().all(|a| a.is_finite() && a.abs() <= 1.0),
            "{k:?}"
        );
    }
}

#[test]
fn motor_write_failures_are_counted_and_stop_the_motors_then_driving_resumes() {
    let (t, r) = run(
        3,
        200,
        Faults {
            drive: Schedule::new().during(51, 61, ActuatorFault::CommandFails(ErrorKind::Other)),
            ..Faults::default()
        },
    );
    assert_eq!(r.actuator_errors, 11);
    for (i, k) in t.iter().enumerate().take(61).skip(50) {
        assert_eq!(
            k.wheels_after,
            (0.0, 0.0),
            "tick {i}: a failed command must stop the wheels"
        );
    }
    assert!(t[62..]
        .iter()
        .all(|k| k.wheels_after != (0.0, 0.0) || k.action == [0.0, 0.0]));
}

#[test]
fn a_controller_that_stops_answering_is_counted_and_the_loop_keeps_its_period() {
    let (t, r) = run(
        4,
        200,
        Faults {
            drive: Schedule::new().during(51, 80, ActuatorFault::Unreachable(ErrorKind::Timeout)),
            ..Faults::default()
        },
    );
    // Nothing reaches the motors (on the robot the controller's time-to-live
    // stops them, docs/serial-protocol.md); every tick still ends and counts it.
    assert_eq!(t.len(), 200);
    assert_eq!(r.actuator_errors, 30);
    assert_eq!(r.stop, runtime::StopReason::TickLimit);
    assert!(t[81..].iter().any(|k| k.wheels_after != (0.0, 0.0)));
}

#[test]
fn a_gamepad_unplugged_mid_correction_stops_the_motors_until_start_after_it_is_back() {
    let (t, _) = run(
        5,
        300,
        Faults {
            input: Schedule::new().during(81, 150, InputFault::Unplugged),
            start_at: Some(170),
            ..Faults::default()
        },
    );
    // Corrections were coming in before the pad went.
    assert!(t[40..80].iter().any(|k| k.learned));
    // Lost in tick 80: stopped in it, held (nothing learnt) until START at 170.
    stopped_during(&t, 80, 169, "unplugged");
    assert!(t[81..170].iter().all(|k| k.held));
    assert!(t[171..].iter().any(|k| k.learned));
    assert!(!t[171].held);
}

#[test]
fn a_flooding_or_broken_input_is_not_learnt_from_and_every_tick_ends() {
    let (t, r) = run(
        6,
        240,
        Faults {
            input: Schedule::new().during(61, 140, InputFault::Error(ErrorKind::InvalidData)),
            ..Faults::default()
        },
    );
    assert_eq!(t.len(), 240);
    assert_eq!(r.ticks, 240);
    assert_eq!(r.input_errors, 80);
    // No correction taken from it (the buffer's replays go on, as they do
    // between corrections).
    assert!(
        t[60..140].iter().all(|k| !k.corrected),
        "a correction from a failing input"
    );
    assert!(t[141..].iter().any(|k| k.corrected));
}

/// The deadline of each tick, ns.
struct Times(Vec<u64>);
impl TickSink for Times {
    fn record(&mut self, r: &TickRecord<'_>) {
        self.0.push(r.deadline.nanos());
    }
}

#[test]
fn a_tick_that_overruns_is_counted_and_the_next_starts_on_a_period_boundary() {
    std::thread::scope(|s| {
        let h = std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn_scoped(s, || {
                let w = RefCell::new(DuckieWorld::new(DuckieConfig::default(), 7));
                let kin = Kinematics::DUCKIETOWN_DEFAULT;
                let mut learner = Box::new(preset::Learner::new(light(), 7));
                let mut hal = Hal {
                    observer: GrayObserver::new(DuckieCamera::new(&w), Features::Pooled).unwrap(),
                    actuator: duckie::actuator(&w, kin),
                    input: DuckieTeacher::new(&w, kin, FeedbackSettings::DUCKIE, 7),
                    monitor: DuckieMonitor::new(&w),
                    clock: dcoach_agent::clock::RealClock,
                };
                let rate = dcoach_sims::World::Duckie.tick_rate_hz();
                let period = (1e9 / rate) as u64;
                let cfg = RunConfig {
                    rate_hz: rate,
                    max_ticks: Some(30),
                    mapping: FeedbackMapping::decoupled(2),
                    learning: true,
                    episode_capacity: 10,
                };
                let mut times = Times(Vec::new());
                // Tick 10's work takes 2.5 periods (a learning step that overruns).
                let slow = std::time::Duration::from_nanos(period * 5 / 2);
                let mut hook = dcoach_tests::AtTickEnd(|end: &TickEnd| {
                    if end.next_tick == 11 {
                        std::thread::sleep(slow);
                    }
                });
                let r = runtime::run_with(
                    &mut learner,
                    &mut hal,
                    &cfg,
                    &Default::default(),
                    &mut times,
                    &mut hook,
                    None,
                );
                // (A loaded machine may overrun elsewhere too: what holds
                // whatever the load is asserted, not a timing.)
                assert!(r.deadline_overruns >= 1);
                let d = &times.0;
                // Tick 10 took 2.5 periods: at least 3 on to the next deadline.
                assert!(d[11] - d[10] >= 3 * period, "{d:?}");
                // Whole periods skipped, never bunched: every step between
                // deadlines is a whole number of periods, at least one.
                for w in d.windows(2) {
                    let step = w[1] - w[0];
                    assert!(step >= period && step.is_multiple_of(period), "{d:?}");
                }
            });
        if let Err(p) = h.unwrap().join() {
            std::panic::resume_unwind(p);
        }
    });
}

/// An actuator that is not faulty, to show the wrapper passes calls through.
#[test]
fn calls_outside_the_schedule_pass_through() {
    struct Count(u32);
    impl ErrorType for Count {
        type Error = ErrorKind;
    }
    impl Actuator for Count {
        fn dim(&self) -> usize {
            1
        }
        fn command(&mut self, _: &[f32]) -> Result<(), ErrorKind> {
            self.0 += 1;
            Ok(())
        }
        fn stop(&mut self) -> Result<(), ErrorKind> {
            Ok(())
        }
    }
    let mut a = FaultyActuator::new(
        Count(0),
        Schedule::new().during(2, 3, ActuatorFault::CommandFails(ErrorKind::Refused)),
    );
    let r: Vec<bool> = (0..5).map(|_| a.command(&[0.0]).is_ok()).collect();
    assert_eq!(r, [true, false, false, true, true]);
    assert_eq!(a.inner.0, 3);
}
