//! Cart-Pole against the real Gymnasium (golden trajectories) and the LQR teacher.

use dcoach_hw::EpisodeEnd;
use dcoach_sims::cartpole::{CartPole, CartPoleParams, LqrController};

#[test]
fn matches_gymnasium_golden_trajectories_bit_for_bit() {
    let text = include_str!("data/cart_pole_golden.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let eps = v["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 20);
    let mut steps_checked = 0;
    let mut ends = [0usize; 2];
    for e in eps {
        let states = e["state"].as_array().unwrap();
        let forces = e["forces"].as_array().unwrap();
        let n = e["n_steps"].as_u64().unwrap() as usize;
        let row =
            |k: usize| -> [f64; 4] { core::array::from_fn(|i| states[k][i].as_f64().unwrap()) };
        let mut w = CartPole::new(CartPoleParams::default(), 0);
        w.reset_to(row(0));
        let mut ret = 0.0;
        for k in 0..n {
            let out = w.step_force(forces[k].as_f64().unwrap());
            ret += out.reward;
            let want = row(k + 1);
            assert_eq!(
                w.state,
                want,
                "seed {} {} step {}",
                e["seed"],
                e["mode"],
                k + 1
            );
            let term = e["terminated"][k].as_bool().unwrap();
            let trunc = e["truncated"][k].as_bool().unwrap();
            match out.end {
                Some(EpisodeEnd::Failed) => assert!(term, "step {k}"),
                Some(EpisodeEnd::TimeLimit) => assert!(trunc && !term, "step {k}"),
                None => assert!(!term && !trunc, "step {k}"),
                Some(other) => panic!("unexpected end {other:?}"),
            }
            if term {
                ends[0] += 1;
            }
            if trunc {
                ends[1] += 1;
            }
            steps_checked += 1;
        }
        assert_eq!(ret, e["ret"].as_f64().unwrap());
    }
    assert!(steps_checked > 2000, "{steps_checked}");
    assert!(
        ends[0] > 0 && ends[1] > 0,
        "both ways of ending are covered: {ends:?}"
    );
}

#[test]
fn lqr_teacher_holds_500_of_500_from_100_random_starts() {
    let p = CartPoleParams::default();
    let ctl = LqrController::new(&p);
    assert!(
        ctl.k.iter().all(|k| k.is_finite() && *k != 0.0),
        "gain {:?}",
        ctl.k
    );
    let mut w = CartPole::new(p, 2024);
    let mut worst = u32::MAX;
    for _ in 0..100 {
        w.reset();
        let mut ret = 0;
        loop {
            let a = ctl.action(&w.state);
            assert!(a.is_finite(), "the LQR action is not a number");
            let out = w.step(a);
            assert!(w.state.iter().all(|v| v.is_finite()));
            ret += 1;
            if let Some(end) = out.end {
                assert_eq!(
                    end,
                    EpisodeEnd::TimeLimit,
                    "the teacher dropped the pole after {ret} steps"
                );
                break;
            }
        }
        worst = worst.min(ret);
    }
    assert_eq!(worst, 500);
}
