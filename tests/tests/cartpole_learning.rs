//! D-COACH learns Cart-Pole through the simulated HAL and the tick runtime
//! (a smaller version of the paper's 30-seed experiment, with margins).

use dcoach_agent::desk::{DeskOptions, World};
use dcoach_agent::experiment::{curve, run_seeds};

const SEEDS: [u64; 8] = [0, 1, 2, 3, 4, 5, 6, 7];

fn base() -> DeskOptions {
    DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            sim: World::CartPole,
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes: 10.0,
            print_episodes: false,
            ..Default::default()
        },
        ..DeskOptions::default()
    }
}

#[test]
fn learns_cartpole_with_the_papers_settings() {
    let results = run_seeds(&base(), &SEEDS, 2).unwrap();
    let c = curve(&results, 10);
    let finals: Vec<f64> = results
        .iter()
        .map(|r| r.final_returns.iter().sum::<f64>() / r.final_returns.len() as f64)
        .collect();
    let final_mean = finals.iter().sum::<f64>() / finals.len() as f64;
    eprintln!("curve {c:?} final {final_mean}");
    // Measured on seeds 0..7: 422 / 462 / 478 at minutes 2 / 5 / 10, final 491.
    assert!(c[1] >= 380.0, "minute 2 mean {} < 380", c[1]);
    assert!(c[4] >= 420.0, "minute 5 mean {} < 420", c[4]);
    assert!(c[9] >= 450.0, "minute 10 mean {} < 450", c[9]);
    assert!(final_mean >= 460.0, "final policy mean {final_mean} < 460");
    // An untrained policy drops the pole within a few dozen steps.
    assert!(c[0] < c[9]);
}

#[test]
fn buffer_with_wrong_feedback_beats_no_buffer_with_perfect_feedback() {
    let noisy = DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            eval_episodes: 0,
            ..Default::default()
        },
        teacher: dcoach_agent::desk::TeacherOverrides {
            p_err: 0.2,
            ..Default::default()
        },
        ..base()
    };
    let plain = DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            eval_episodes: 0,
            ..Default::default()
        },
        learner: dcoach_agent::desk::LearnerOverrides {
            use_buffer: false,
            ..Default::default()
        },
        ..base()
    };
    let a: f64 = curve(&run_seeds(&noisy, &SEEDS, 2).unwrap(), 10)
        .iter()
        .sum();
    let b: f64 = curve(&run_seeds(&plain, &SEEDS, 2).unwrap(), 10)
        .iter()
        .sum();
    eprintln!("area with buffer, P_err 0.2: {a}; without buffer, P_err 0: {b}");
    // Measured on seeds 0..7: 4434 vs 3647 (+787).
    assert!(a - b >= 400.0, "buffer advantage {} < 400", a - b);
}
