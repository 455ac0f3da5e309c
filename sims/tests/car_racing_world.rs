//! Car Racing world: episode rules, HAL handles, teacher score, no allocation per step.
use core::cell::RefCell;
use dcoach_hw::{Actuator, Camera, CorrectionInput, EpisodeEnd, EpisodeMonitor, TeacherSignals};
use dcoach_sims::car_racing::{
    evaluate_teacher, CarRacing, CarRacingActuator, CarRacingCamera, CarRacingConfig,
    CarRacingMonitor, CarRacingTeacher, EndReason, PathFollower, PursuitParams,
};
use dcoach_sims::FeedbackSettings;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static COUNT: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    // Only the test thread that armed it counts (tests run in parallel).
    static ARMED: Cell<bool> = const { Cell::new(false) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            COUNT.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static A: Counting = Counting;

#[test]
fn steps_renders_and_resets_do_not_allocate() {
    let mut w = CarRacing::new(CarRacingConfig::default(), 3);
    let mut f = PathFollower::new(PursuitParams::default());
    ARMED.with(|a| a.set(true));
    for ep in 0..3u64 {
        w.reset(100 + ep);
        f.reset();
        for _ in 0..300 {
            let a = f.action(&w.track, &w.car);
            if w.step(a).end.is_some() {
                break;
            }
        }
    }
    ARMED.with(|a| a.set(false));
    assert_eq!(
        COUNT.load(Ordering::SeqCst),
        0,
        "allocations during steps/resets"
    );
}

#[test]
fn first_reward_includes_the_two_start_tiles() {
    let mut w = CarRacing::new(
        CarRacingConfig {
            render: false,
            ..Default::default()
        },
        0,
    );
    assert_eq!(w.n_tiles(), 319);
    assert_eq!(w.visited_count, 2);
    let s = w.step([0.0, 0.0, 0.0]);
    assert!(
        (s.reward - (2000.0 / 319.0 - 0.1)).abs() < 1e-9,
        "{}",
        s.reward
    );
    assert!(s.end.is_none());
    // Coasting at rest: −0.1 per step until the time limit.
    let mut last = s;
    for _ in 1..1000 {
        last = w.step([0.0, 0.0, 0.0]);
        if last.end.is_some() {
            break;
        }
    }
    assert_eq!(w.steps, 1000);
    assert_eq!(last.end, Some(EndReason::TimeLimit));
    assert!((last.reward + 0.1).abs() < 1e-9);
}

#[test]
fn lap_flag_with_a_tiny_percentage_ends_at_the_first_step() {
    let cfg = CarRacingConfig {
        lap_complete_percent: 0.005,
        render: false,
        ..Default::default()
    };
    let mut w = CarRacing::new(cfg, 0);
    assert_eq!(w.step([0.0, 0.0, 0.0]).end, Some(EndReason::LapFinished));
    let cfg = CarRacingConfig {
        lap_complete_percent: 0.95,
        render: false,
        ..Default::default()
    };
    let mut w = CarRacing::new(cfg, 0);
    assert_eq!(w.step([0.0, 0.0, 0.0]).end, None);
}

#[test]
fn no_progress_option_and_playfield_exit() {
    let cfg = CarRacingConfig {
        no_progress_steps: Some(100),
        render: false,
        ..Default::default()
    };
    let mut w = CarRacing::new(cfg, 1);
    let mut n = 0;
    loop {
        n += 1;
        if let Some(e) = w.step([0.0, 0.0, 0.0]).end {
            assert_eq!(e, EndReason::NoProgress);
            break;
        }
    }
    assert_eq!(n, 100);
    // Put the car just inside the east edge heading east (angle −π/2) at
    // speed: it leaves the 333.3 m square and gets −100.
    let mut w = CarRacing::new(
        CarRacingConfig {
            render: false,
            ..Default::default()
        },
        1,
    );
    w.car.angle = -core::f64::consts::FRAC_PI_2;
    w.car.set_position([333.0, 0.0]);
    w.car.vel = [30.0, 0.0];
    let mut last = None;
    for _ in 0..1000 {
        let s = w.step([0.0, 0.0, 0.0]);
        if s.end.is_some() {
            last = Some(s);
            break;
        }
    }
    let s = last.expect("ended");
    assert_eq!(s.end, Some(EndReason::OutOfPlayfield));
    assert_eq!(s.reward, -100.0);
}

#[test]
fn teacher_scores_above_900_on_twenty_tracks() {
    let r = evaluate_teacher(PursuitParams::default(), 0..20, false);
    let mean = r.iter().map(|e| e.score).sum::<f64>() / 20.0;
    let good = r.iter().filter(|e| e.score >= 900.0).count();
    println!("teacher seeds 0..19: mean {mean:.2}, {good}/20 >= 900");
    assert!(mean >= 905.0, "mean {mean}");
    assert!(good >= 17, "{good}");
}

#[test]
fn a_gas_gain_eases_off_near_the_speed_target_and_still_drives() {
    let mut world = CarRacing::new(CarRacingConfig::default(), 0);
    world.reset(3);
    let params = PursuitParams {
        gas_gain: 0.1,
        ..Default::default()
    };
    let (mut floor, mut gain) = (
        PathFollower::new(PursuitParams::default()),
        PathFollower::new(params),
    );
    let (mut eased, mut below) = (0, 0);
    for _ in 0..400 {
        let a = floor.action(&world.track, &world.car);
        let b = gain.action(&world.track, &world.car);
        let short = gain.v_target - world.car.speed();
        if short > 0.0 && a[1] > 0.0 {
            below += 1;
            let want = (0.1 * short).min(1.0) as f32;
            assert!(
                (b[1] - want).abs() < 1e-6,
                "gas {} for {short} m/s short",
                b[1]
            );
            eased += (b[1] < 1.0) as u32;
        }
        assert_eq!(a[2], b[2], "braking is unchanged");
        world.step(b);
    }
    assert!(
        below > 100 && eased > 10,
        "{below} steps below the target, {eased} eased"
    );
    let r = evaluate_teacher(params, 0..10, false);
    let mean = r.iter().map(|e| e.score).sum::<f64>() / 10.0;
    println!("gas gain 0.1, seeds 0..9: mean {mean:.2}");
    assert!(mean >= 890.0, "mean {mean}");
    assert!(dcoach_sims::car_racing::check_gas_gain(-0.1).is_err());
    assert!(dcoach_sims::car_racing::check_gas_gain(f64::NAN).is_err());
    assert_eq!(dcoach_sims::car_racing::check_gas_gain(0.0), Ok(0.0));
}

#[test]
fn a_horizon_cap_ignores_far_bends_and_a_braking_profile_heeds_them() {
    let mut world = CarRacing::new(CarRacingConfig::default(), 0);
    world.reset(0);
    let base = PursuitParams {
        gas_gain: 0.1,
        a_lat: 150.0,
        ..Default::default()
    };
    let mut plain = PathFollower::new(base);
    let mut capped = PathFollower::new(PursuitParams {
        horizon_max: 20.0,
        ..base
    });
    let mut profile = PathFollower::new(PursuitParams {
        decel: 60.0,
        ..base
    });
    let (mut faster, mut slower) = (0, 0);
    for _ in 0..600 {
        let a = plain.action(&world.track, &world.car);
        capped.action(&world.track, &world.car);
        profile.action(&world.track, &world.car);
        // Fewer bends count with the cap, more with the profile.
        assert!(capped.v_target >= plain.v_target, "cap");
        assert!(profile.v_target <= plain.v_target, "profile");
        faster += (capped.v_target > plain.v_target) as u32;
        slower += (profile.v_target < plain.v_target) as u32;
        world.step(a);
    }
    assert!(
        faster > 20 && slower > 20,
        "{faster} faster, {slower} slower"
    );
    // The cap brakes only for bends in view and still drives well.
    let r = evaluate_teacher(capped.params, 0..10, false);
    let mean = r.iter().map(|e| e.score).sum::<f64>() / 10.0;
    println!("horizon at most 20 m, seeds 0..9: mean {mean:.2}");
    assert!(mean >= 900.0, "mean {mean}");
}

#[test]
fn hal_handles_drive_episodes_and_the_teacher_corrects() {
    let world = RefCell::new(CarRacing::with_run_seed(CarRacingConfig::default(), 42));
    let first_seed = world.borrow().seed;
    let mut cam = CarRacingCamera::new(&world);
    let mut act = CarRacingActuator::new(&world);
    let mut mon = CarRacingMonitor::new(&world);
    let settings = FeedbackSettings {
        alpha: 1.0,
        tau: 0.0,
        p_err: 0.0,
        dead_zone: [0.0; dcoach_sims::MAX_DIMS],
    };
    let mut teacher = CarRacingTeacher::new(&world, PursuitParams::default(), settings, 7);
    let mut frame = vec![0u8; cam.format().len()];
    let mut sig = TeacherSignals::NONE;
    assert_eq!(act.dim(), 3);
    let st0 = cam.capture(&mut frame).unwrap();
    // An agent that never steers nor brakes, always full gas: the teacher asks
    // for less gas sometimes and steers; corrections point towards the teacher.
    let mut ends = 0;
    let mut held_any = 0u32;
    let mut seeds = vec![first_seed];
    for _ in 0..2500 {
        cam.capture(&mut frame).unwrap();
        let a = [0.0f32, 0.5, 0.0];
        act.command(&a).unwrap();
        teacher.poll(&a, &mut sig).unwrap();
        held_any |= sig.held;
        let ta = teacher.last_teacher_action;
        for d in 0..3u8 {
            let diff = ta[d as usize] - a[d as usize];
            if diff > 0.0 {
                assert!(sig.is_held(2 * d));
            } else if diff < 0.0 {
                assert!(sig.is_held(2 * d + 1));
            }
        }
        let o = mon.outcome();
        if let Some(e) = o.end {
            assert!(matches!(
                e,
                EpisodeEnd::Failed | EpisodeEnd::TimeLimit | EpisodeEnd::Completed
            ));
            ends += 1;
            mon.reset().unwrap();
            seeds.push(world.borrow().seed);
        }
    }
    assert!(ends >= 2, "{ends}");
    assert!(held_any & 0b11 != 0, "steer corrections given");
    let st1 = cam.capture(&mut frame).unwrap();
    assert!(st1.time > st0.time && st1.sequence != st0.sequence);
    // The seed sequence is a function of the run seed alone.
    let again = CarRacing::with_run_seed(
        CarRacingConfig {
            render: false,
            ..Default::default()
        },
        42,
    );
    assert_eq!(again.seed, first_seed);
    let mut again = again;
    for s in &seeds[1..] {
        again.next_episode();
        assert_eq!(again.seed, *s);
    }
    act.stop().unwrap();
}

#[test]
fn same_teacher_scores_as_in_gymnasium_on_seeds_0_to_99() {
    // The same controller (a Python port of PathFollower) run inside real
    // Gymnasium 1.4.0 on the same seeds.
    let g: serde_json::Value =
        serde_json::from_str(include_str!("data/car_racing_teacher_gym_scores.json")).unwrap();
    let eps = g["episodes"].as_array().unwrap();
    let seeds: Vec<u64> = eps.iter().map(|e| e["seed"].as_u64().unwrap()).collect();
    let ours = evaluate_teacher(PursuitParams::default(), seeds.iter().copied(), false);
    let mut sum_diff = 0.0;
    let mut max_diff: f64 = 0.0;
    for (e, o) in eps.iter().zip(&ours) {
        let d = o.score - e["score"].as_f64().unwrap();
        sum_diff += d;
        max_diff = max_diff.max(d.abs());
        assert!(
            d.abs() <= 3.0,
            "seed {}: ours {} gym {}",
            o.seed,
            o.score,
            e["score"]
        );
    }
    let n = ours.len() as f64;
    let mean = ours.iter().map(|e| e.score).sum::<f64>() / n;
    let ge = ours.iter().filter(|e| e.score >= 900.0).count();
    println!("teacher seeds 0..99: ours mean {mean:.2} ({ge} >= 900); mean diff to Gymnasium {:.3}, max |diff| {max_diff:.2}", sum_diff / n);
    assert!((sum_diff / n).abs() < 0.5);
    assert!(mean >= 910.0, "mean {mean}");
    assert!(ge >= 95, "{ge}");
}

#[test]
fn teaching_tracks_are_the_hardest_candidate_and_picking_does_not_allocate() {
    use dcoach_sims::car_racing::world::episode_seed;
    use dcoach_sims::car_racing::{Pcg64, Track};
    let cfg = |n| CarRacingConfig {
        render: false,
        track_choice: n,
        ..Default::default()
    };
    let mut plain = CarRacing::with_run_seed(cfg(1), 5);
    let mut hard = CarRacing::with_run_seed(cfg(3), 5);
    let mut t = Track::new();
    let (mut h_plain, mut h_hard) = (0.0, 0.0);
    COUNT.store(0, Ordering::SeqCst);
    for k in 0..12u64 {
        // Candidate c is episode_seed(run + c·2⁴⁰, k); candidate 0 the random track.
        let cands: Vec<(f64, u64)> = (0..3u64)
            .map(|c| {
                let s = episode_seed(5u64.wrapping_add(c << 40), k);
                t.generate(&mut Pcg64::from_seed(s));
                (t.hardness(), s)
            })
            .collect();
        let best = cands
            .iter()
            .fold(cands[0], |b, c| if c.0 > b.0 { *c } else { b });
        assert_eq!(
            plain.seed, cands[0].1,
            "episode {k}: track choice 1 is the random track"
        );
        assert_eq!(hard.seed, best.1, "episode {k}: the hardest of three");
        h_plain += plain.track.hardness();
        h_hard += hard.track.hardness();
        ARMED.with(|a| a.set(true));
        plain.next_episode();
        hard.next_episode();
        ARMED.with(|a| a.set(false));
    }
    assert_eq!(
        COUNT.load(Ordering::SeqCst),
        0,
        "allocations while picking tracks"
    );
    // The hardest of three is well above a random track on average.
    assert!(
        h_hard / 12.0 > h_plain / 12.0 + 0.5,
        "mean hardness {} vs {}",
        h_hard / 12.0,
        h_plain / 12.0
    );
}
