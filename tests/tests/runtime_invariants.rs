//! Invariants of the tick runtime: no allocation during ticks, bit-for-bit
//! determinism, the motors stopped when the learner panics.

use dcoach_agent::alloc_count::{self, CountingAllocator};
use dcoach_agent::desk::{self, DeskOptions};
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::preset::cartpole;
use dcoach_agent::runtime::{self, Hal, RunConfig, StateObserver, TickRecord, TickSink};
use dcoach_hw::{Actuator, ErrorType};
use dcoach_sims::cartpole::{
    CartPole, CartPoleMonitor, CartPoleParams, CartPoleSensor, CartPoleTeacher,
};
use dcoach_sims::{FeedbackSettings, SimClock};
use std::cell::RefCell;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn short(seed: u64) -> DeskOptions {
    DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            eval_episodes: 2,
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes: 3.0,
            seed,
            print_episodes: false,
            ..Default::default()
        },
        ..DeskOptions::default()
    }
}

#[test]
fn a_whole_learning_run_allocates_nothing_during_ticks() {
    let r = desk::run(&short(3)).unwrap();
    assert!(
        r.report.allocation_counting,
        "the counting allocator must be installed"
    );
    assert!(r.report.ticks > 4000);
    assert!(
        r.summary["corrections"].as_u64().unwrap() > 500,
        "the run must learn, not idle"
    );
    assert_eq!(r.report.allocations_during_ticks, 0);
    assert_eq!(r.report.frees_during_ticks, 0);
    assert_eq!(r.summary["allocations_during_ticks"], 0);
}

/// A sink that allocates: the counter must see it (the test above can fail).
struct Leaky(Vec<Vec<u8>>);
impl TickSink for Leaky {
    fn record(&mut self, rec: &TickRecord<'_>) {
        if rec.t.is_multiple_of(100) {
            self.0.push(vec![0u8; 16]);
        }
    }
}

fn cartpole_hal_run(sink: &mut dyn TickSink, ticks: u64) -> runtime::RunReport {
    let world = RefCell::new(CartPole::new(CartPoleParams::default(), 1));
    let mut learner = Box::new(cartpole::Learner::new(cartpole::config(), 1));
    let mut hal = Hal {
        observer: StateObserver(CartPoleSensor(&world)),
        actuator: dcoach_sims::cartpole::CartPoleActuator(&world),
        input: CartPoleTeacher::new(&world, FeedbackSettings::CART_POLE, 1),
        monitor: CartPoleMonitor(&world),
        clock: SimClock::new(),
    };
    let cfg = RunConfig {
        rate_hz: dcoach_sims::World::CartPole.tick_rate_hz(),
        max_ticks: Some(ticks),
        mapping: FeedbackMapping::decoupled(1),
        learning: true,
        episode_capacity: ticks as usize + 1,
    };
    runtime::run(&mut learner, &mut hal, &cfg, sink)
}

#[test]
fn the_counter_sees_an_allocation_inside_a_tick() {
    let mut leaky = Leaky(Vec::with_capacity(1));
    let r = cartpole_hal_run(&mut leaky, 1000);
    assert!(
        r.allocations_during_ticks >= 10,
        "counted {}",
        r.allocations_during_ticks
    );
    // Outside ticks nothing is counted.
    let before = alloc_count::allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    drop(v);
    assert_eq!(alloc_count::allocations(), before);
}

#[test]
fn same_seed_same_weights_other_seed_other_weights() {
    let a = desk::run(&short(11)).unwrap();
    let b = desk::run(&short(11)).unwrap();
    let c = desk::run(&short(12)).unwrap();
    assert_eq!(a.weights_sha256, b.weights_sha256);
    assert_eq!(a.summary["episodes"], b.summary["episodes"]);
    assert_ne!(a.weights_sha256, c.weights_sha256);
}

/// An actuator that records stops, to check the runtime's safe stop.
struct Motors<'a> {
    world: &'a RefCell<CartPole>,
    stops: &'a std::cell::Cell<u32>,
}
impl ErrorType for Motors<'_> {
    type Error = core::convert::Infallible;
}
impl Actuator for Motors<'_> {
    fn dim(&self) -> usize {
        1
    }
    fn command(&mut self, a: &[f32]) -> Result<(), Self::Error> {
        self.world.borrow_mut().step(a[0]);
        Ok(())
    }
    fn stop(&mut self) -> Result<(), Self::Error> {
        self.stops.set(self.stops.get() + 1);
        Ok(())
    }
}

struct Panicky;
impl TickSink for Panicky {
    fn record(&mut self, rec: &TickRecord<'_>) {
        if rec.t == 50 {
            panic!("injected fault in tick 50");
        }
    }
}

#[test]
fn a_panic_during_a_tick_stops_the_motors_before_unwinding() {
    let stops = std::cell::Cell::new(0);
    let world = RefCell::new(CartPole::new(CartPoleParams::default(), 5));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut learner = Box::new(cartpole::Learner::new(cartpole::config(), 5));
        let mut hal = Hal {
            observer: StateObserver(CartPoleSensor(&world)),
            actuator: Motors {
                world: &world,
                stops: &stops,
            },
            input: CartPoleTeacher::new(&world, FeedbackSettings::CART_POLE, 5),
            monitor: CartPoleMonitor(&world),
            clock: SimClock::new(),
        };
        let cfg = RunConfig {
            rate_hz: 22.5,
            max_ticks: Some(100),
            mapping: FeedbackMapping::decoupled(1),
            learning: true,
            episode_capacity: 101,
        };
        runtime::run(&mut learner, &mut hal, &cfg, &mut Panicky)
    }));
    assert!(result.is_err(), "the panic must propagate");
    assert_eq!(
        stops.get(),
        1,
        "the motors must be stopped exactly once on the way out"
    );
}

/// Keeps the last tick's policy parameters.
struct LastPolicy(Vec<f32>);

impl TickSink for LastPolicy {
    fn record(&mut self, rec: &TickRecord<'_>) {
        // Sized before the run: copying does not allocate.
        self.0.copy_from_slice(rec.policy);
    }
}

#[test]
fn the_tick_record_carries_the_deployed_policy_the_weight_average_when_kept() {
    let world = RefCell::new(CartPole::new(CartPoleParams::default(), 1));
    let mut cfg_l = cartpole::config();
    cfg_l.average_ticks = 50;
    let mut learner = Box::new(cartpole::Learner::new(cfg_l, 1));
    let mut hal = Hal {
        observer: StateObserver(CartPoleSensor(&world)),
        actuator: dcoach_sims::cartpole::CartPoleActuator(&world),
        input: CartPoleTeacher::new(&world, FeedbackSettings::CART_POLE, 1),
        monitor: CartPoleMonitor(&world),
        clock: SimClock::new(),
    };
    let cfg = RunConfig {
        rate_hz: dcoach_sims::World::CartPole.tick_rate_hz(),
        max_ticks: Some(300),
        mapping: FeedbackMapping::decoupled(1),
        learning: true,
        episode_capacity: 301,
    };
    let mut sink = LastPolicy(vec![0.0; cartpole::Policy::PARAMS]);
    runtime::run(&mut learner, &mut hal, &cfg, &mut sink);
    assert_eq!(sink.0.as_slice(), learner.average.params());
    assert_ne!(sink.0.as_slice(), learner.policy.params());
}

/// Every 7th observation NaN (a broken sensor or encoder).
struct Flaky<'a>(StateObserver<CartPoleSensor<'a>>, u64);
impl runtime::Observer<4> for Flaky<'_> {
    fn observe(&mut self, out: &mut [f32; 4]) -> Result<dcoach_hw::Stamp, dcoach_hw::ErrorKind> {
        let st = self.0.observe(out)?;
        self.1 += 1;
        if self.1.is_multiple_of(7) {
            out[2] = f32::NAN;
        }
        Ok(st)
    }
}

/// Stops and commands seen, with each command's finiteness.
struct Seen(Vec<Option<bool>>);
impl TickSink for Seen {
    fn record(&mut self, rec: &TickRecord<'_>) {
        self.0
            .push((!rec.sense_failed).then(|| rec.action.iter().all(|a| a.is_finite())));
    }
}

#[test]
fn a_nan_observation_stops_the_motors_for_its_tick_and_is_not_learnt() {
    let world = RefCell::new(CartPole::new(CartPoleParams::default(), 2));
    let mut learner = Box::new(cartpole::Learner::new(cartpole::config(), 2));
    let mut hal = Hal {
        observer: Flaky(StateObserver(CartPoleSensor(&world)), 0),
        actuator: dcoach_sims::cartpole::CartPoleActuator(&world),
        input: CartPoleTeacher::new(&world, FeedbackSettings::CART_POLE, 2),
        monitor: CartPoleMonitor(&world),
        clock: SimClock::new(),
    };
    let cfg = RunConfig {
        rate_hz: dcoach_sims::World::CartPole.tick_rate_hz(),
        max_ticks: Some(2100),
        mapping: FeedbackMapping::decoupled(1),
        learning: true,
        episode_capacity: 2101,
    };
    let mut seen = Seen(Vec::new());
    let r = runtime::run(&mut learner, &mut hal, &cfg, &mut seen);
    assert_eq!(r.sense_failures, 300);
    assert_eq!(seen.0.iter().filter(|s| s.is_none()).count(), 300);
    assert!(seen.0.iter().flatten().all(|finite| *finite));
    assert!(learner.stats.corrections > 100, "it still learns between");
    assert!(learner.policy.params().iter().all(|p| p.is_finite()));
}
