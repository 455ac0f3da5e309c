//! Safety of the tick runtime on the Duckie simulator's HALs: a camera that
//! stops delivering, the emergency stop, a panic inside a tick, the robot's
//! wait for START; and no allocation during a Duckie learning run.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::duckie as preset;
use dcoach_agent::gray_observer::{Features, GrayObserver};
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::runtime::{self, Hal, RunConfig, RunControl, TickEnd, TickRecord, TickSink};
use dcoach_hw::{
    Actuator, Camera, ControlEvents, CorrectionInput, EpisodeEnd, ErrorKind, ErrorType,
    FrameFormat, Kinematics, Stamp, TeacherSignals,
};
use dcoach_robot::robot::RobotMonitor;
use dcoach_sims::duckie::{
    self, DuckieActuator, DuckieCamera, DuckieConfig, DuckieMonitor, DuckieTeacher, DuckieWorld,
};
use dcoach_sims::{FeedbackSettings, SimClock};
use std::cell::RefCell;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Ev {
    Capture(bool),
    Command([f32; 2]),
    Stop((f32, f32)),
}

type Log = RefCell<Vec<Ev>>;

/// The simulated camera, failing (timeout) for captures `fail.0..fail.1` (1-based).
struct FlakyCamera<'a> {
    inner: DuckieCamera<'a>,
    log: &'a Log,
    fail: (u32, u32),
    n: u32,
}
impl ErrorType for FlakyCamera<'_> {
    type Error = ErrorKind;
}
impl Camera for FlakyCamera<'_> {
    fn format(&self) -> FrameFormat {
        self.inner.format()
    }
    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, ErrorKind> {
        self.n += 1;
        let ok = !(self.fail.0..self.fail.1).contains(&self.n);
        self.log.borrow_mut().push(Ev::Capture(ok));
        if !ok {
            return Err(ErrorKind::Timeout);
        }
        Ok(self.inner.capture(out).unwrap())
    }
}

/// The robot's actuator code over the simulated motors, logging every call.
struct LoggedDrive<'a> {
    inner: DuckieActuator<'a>,
    world: &'a RefCell<DuckieWorld>,
    log: &'a Log,
}
impl ErrorType for LoggedDrive<'_> {
    type Error = core::convert::Infallible;
}
impl Actuator for LoggedDrive<'_> {
    fn dim(&self) -> usize {
        2
    }
    fn command(&mut self, a: &[f32]) -> Result<(), Self::Error> {
        self.log.borrow_mut().push(Ev::Command([a[0], a[1]]));
        self.inner.command(a)
    }
    fn stop(&mut self) -> Result<(), Self::Error> {
        self.inner.stop()?;
        self.log
            .borrow_mut()
            .push(Ev::Stop(self.world.borrow().wheels));
        Ok(())
    }
}

/// The simulated teacher plus control events injected at given ticks.
struct Scripted<'a> {
    teacher: DuckieTeacher<'a>,
    script: Vec<(u64, ControlEvents)>,
    t: u64,
}
impl ErrorType for Scripted<'_> {
    type Error = core::convert::Infallible;
}
impl CorrectionInput for Scripted<'_> {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Self::Error> {
        self.teacher.poll(action, out)?;
        for (t, e) in &self.script {
            if *t == self.t {
                out.events.insert(*e);
            }
        }
        self.t += 1;
        Ok(())
    }
}

/// Per tick: (held stopped, sense failed, learner updates).
struct Ticks(Vec<(bool, bool, u8)>);
impl TickSink for Ticks {
    fn record(&mut self, r: &TickRecord<'_>) {
        self.0.push((r.estopped, r.sense_failed, r.learn.updates));
    }
}

/// The preset with small mini-batches: these tests check safety, not learning.
fn light() -> dcoach_agent::LearnerConfig {
    let mut c = preset::config();
    c.batch_size = 4;
    c
}

fn cfg(ticks: u64) -> RunConfig {
    RunConfig {
        rate_hz: dcoach_sims::World::Duckie.tick_rate_hz(),
        max_ticks: Some(ticks),
        mapping: FeedbackMapping::decoupled(2),
        learning: true,
        episode_capacity: 1000,
    }
}

/// Splits the event log into ticks (each starts with a capture).
fn per_tick(log: &[Ev]) -> Vec<Vec<Ev>> {
    let mut out: Vec<Vec<Ev>> = Vec::new();
    for e in log {
        if matches!(e, Ev::Capture(_)) {
            out.push(Vec::new());
        }
        out.last_mut().unwrap().push(*e);
    }
    out
}

/// Runs `f` on a thread with a stack large enough for the Duckie learner (3.7 MB).
fn big_stack(f: impl FnOnce() + Send) {
    std::thread::scope(|s| {
        let h = std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn_scoped(s, f)
            .unwrap();
        if let Err(p) = h.join() {
            std::panic::resume_unwind(p);
        }
    });
}

/// The Duckie world's camera (failing for captures `fail.0..fail.1`) and
/// drive, both logging into `log`, with `input` and `monitor`.
fn logged_hal<'a, C, E>(
    w: &'a RefCell<DuckieWorld>,
    log: &'a Log,
    fail: (u32, u32),
    input: C,
    monitor: E,
) -> Hal<GrayObserver<FlakyCamera<'a>>, LoggedDrive<'a>, C, E, SimClock> {
    let camera = FlakyCamera {
        inner: DuckieCamera::new(w),
        log,
        fail,
        n: 0,
    };
    Hal {
        observer: GrayObserver::new(camera, Features::Pooled).unwrap(),
        actuator: LoggedDrive {
            inner: duckie::actuator(w, Kinematics::DUCKIETOWN_DEFAULT),
            world: w,
            log,
        },
        input,
        monitor,
        clock: SimClock::new(),
    }
}

fn world(seed: u64) -> RefCell<DuckieWorld> {
    RefCell::new(DuckieWorld::new(DuckieConfig::default(), seed))
}

#[test]
fn a_camera_that_stops_delivering_stops_the_motors_in_the_same_tick() {
    big_stack(a_camera_that_stops_delivering_stops_the_motors_in_the_same_tick_body);
}

fn a_camera_that_stops_delivering_stops_the_motors_in_the_same_tick_body() {
    let w = world(1);
    let log = RefCell::new(Vec::with_capacity(10_000));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut learner = Box::new(preset::Learner::new(light(), 1));
    let mut hal = logged_hal(
        &w,
        &log,
        (101, 131),
        DuckieTeacher::new(&w, kin, FeedbackSettings::DUCKIE, 1),
        DuckieMonitor::new(&w),
    );
    let mut ticks = Ticks(Vec::with_capacity(400));
    let r = runtime::run(&mut learner, &mut hal, &cfg(300), &mut ticks);
    assert_eq!(r.sense_failures, 30);
    let log = log.into_inner();
    let t = per_tick(&log);
    assert_eq!(t.len(), 300);
    for (i, tick) in t.iter().enumerate() {
        let failed = tick[0] == Ev::Capture(false);
        assert_eq!(failed, (100..130).contains(&i), "tick {i}");
        assert_eq!(ticks.0[i].1, failed);
        if failed {
            // Zero wheels in the same tick, no command, nothing learned.
            assert!(
                tick.iter().all(|e| !matches!(e, Ev::Command(_))),
                "tick {i}: {tick:?}"
            );
            assert!(tick.contains(&Ev::Stop((0.0, 0.0))), "tick {i}: {tick:?}");
            assert_eq!(ticks.0[i].2, 0, "tick {i} learned from a missing frame");
        } else {
            assert!(matches!(tick[1], Ev::Command(_)), "tick {i}: {tick:?}");
        }
    }
    // The run goes on once frames come back, and stops the motors at the end.
    assert!(matches!(log.last(), Some(Ev::Stop((0.0, 0.0)))));
}

#[test]
fn the_emergency_stop_holds_the_motors_until_start() {
    big_stack(the_emergency_stop_holds_the_motors_until_start_body);
}

fn the_emergency_stop_holds_the_motors_until_start_body() {
    held_from_50_to_start_at_120(ControlEvents::EMERGENCY_STOP);
}

#[test]
fn a_lost_gamepad_stops_the_motors_as_an_emergency_stop_until_start() {
    // Without its input the teacher has no emergency stop: the robot must not drive on.
    big_stack(|| held_from_50_to_start_at_120(ControlEvents::LINK_LOST));
}

/// `event` at tick 50, START at 120: the motors stopped within tick 50,
/// held (nothing learnt) to 120, driving again after.
fn held_from_50_to_start_at_120(event: ControlEvents) {
    let w = world(2);
    let log = RefCell::new(Vec::with_capacity(10_000));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut learner = Box::new(preset::Learner::new(light(), 2));
    let script = vec![(50, event), (120, ControlEvents::START)];
    let mut hal = logged_hal(
        &w,
        &log,
        (0, 0),
        Scripted {
            teacher: DuckieTeacher::new(&w, kin, FeedbackSettings::DUCKIE, 2),
            script,
            t: 0,
        },
        DuckieMonitor::new(&w),
    );
    let mut ticks = Ticks(Vec::with_capacity(400));
    runtime::run(&mut learner, &mut hal, &cfg(200), &mut ticks);
    let log = log.into_inner();
    let t = per_tick(&log);
    // Tick 50: acted, then the stop came: stopped within the tick.
    assert!(matches!(t[50][1], Ev::Command(_)) && t[50].contains(&Ev::Stop((0.0, 0.0))));
    for (i, tick) in t.iter().enumerate().take(121).skip(51) {
        assert!(
            tick.iter().all(|e| !matches!(e, Ev::Command(_))),
            "tick {i} drove during the emergency stop"
        );
        assert!(ticks.0[i].0, "tick {i} must be marked held");
        assert_eq!(
            ticks.0[i].2, 0,
            "tick {i} learned during the emergency stop"
        );
    }
    for (i, tick) in t.iter().enumerate().take(200).skip(121) {
        assert!(
            matches!(tick[1], Ev::Command(_)),
            "tick {i} should drive again after START"
        );
    }
}

#[test]
fn a_panic_in_the_learner_stops_the_motors_before_unwinding() {
    big_stack(a_panic_in_the_learner_stops_the_motors_before_unwinding_body);
}

fn a_panic_in_the_learner_stops_the_motors_before_unwinding_body() {
    let w = world(3);
    let log = RefCell::new(Vec::with_capacity(10_000));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut learner = Box::new(preset::Learner::new(light(), 3));
        let mut hal = logged_hal(
            &w,
            &log,
            (0, 0),
            DuckieTeacher::new(&w, kin, FeedbackSettings::DUCKIE, 3),
            DuckieMonitor::new(&w),
        );
        runtime::run_with(
            &mut learner,
            &mut hal,
            &cfg(200),
            &RunControl::default(),
            &mut (),
            // Panics inside the tick, right after learning.
            &mut dcoach_tests::AtTickEnd(|end: &TickEnd| {
                if end.next_tick == 80 {
                    panic!("injected learner fault");
                }
            }),
            None,
        )
    }));
    assert!(result.is_err(), "the panic must propagate");
    let log = log.into_inner();
    assert_eq!(per_tick(&log).len(), 80);
    assert_eq!(
        log.last(),
        Some(&Ev::Stop((0.0, 0.0))),
        "the motors must be stopped on the way out"
    );
    assert_eq!(w.borrow().wheels, (0.0, 0.0));
}

#[test]
fn on_the_robot_episodes_wait_for_start_and_end_at_the_button_or_the_limit() {
    big_stack(on_the_robot_episodes_wait_for_start_and_end_at_the_button_or_the_limit_body);
}

fn on_the_robot_episodes_wait_for_start_and_end_at_the_button_or_the_limit_body() {
    let w = world(4);
    let log = RefCell::new(Vec::with_capacity(10_000));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut learner = Box::new(preset::Learner::new(light(), 4));
    // START at 10; end-episode button at 35; START again at 70; 1 s limit (30 ticks).
    let script = vec![
        (10, ControlEvents::START),
        (35, ControlEvents::END_EPISODE),
        (70, ControlEvents::START),
        (75, ControlEvents::TOGGLE_PAUSE),
    ];
    let mut hal = logged_hal(
        &w,
        &log,
        (0, 0),
        Scripted {
            teacher: DuckieTeacher::new(&w, kin, FeedbackSettings::DUCKIE, 4),
            script,
            t: 0,
        },
        RobotMonitor::new(dcoach_sims::World::Duckie.tick_rate_hz(), 1.0),
    );
    let mut ticks = Ticks(Vec::with_capacity(400));
    let r = runtime::run(&mut learner, &mut hal, &cfg(130), &mut ticks);
    let log = log.into_inner();
    let t = per_tick(&log);
    let drove = |i: usize| t[i].iter().any(|e| matches!(e, Ev::Command(_)));
    for i in 0..=10 {
        assert!(!drove(i), "tick {i}: the robot must wait for START");
    }
    for i in 11..=35 {
        assert!(drove(i), "tick {i}");
    }
    for i in 36..=70 {
        assert!(
            !drove(i),
            "tick {i}: stopped after the end-episode button until START"
        );
    }
    for i in 71..=100 {
        assert!(drove(i), "tick {i}");
    }
    assert!(
        !drove(101),
        "the 1 s limit ended the episode; waiting again"
    );
    // Learning paused from tick 75 on (the pad's pause button).
    assert!(ticks.0[71..75].iter().any(|x| x.2 > 0));
    assert!(ticks.0[76..].iter().all(|x| x.2 == 0));
    assert_eq!(r.episodes.len(), 2);
    assert_eq!(r.episodes[0].end, Some(EpisodeEnd::Teacher));
    assert_eq!(r.episodes[0].steps, 25);
    assert_eq!(r.episodes[1].end, Some(EpisodeEnd::TimeLimit));
    assert_eq!(r.episodes[1].steps, 30);
}
