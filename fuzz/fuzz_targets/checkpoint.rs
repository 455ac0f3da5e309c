//! Checkpoints (`.dck`): inspected without a learner, then restored into one.
#![no_main]
use dcoach_agent::checkpoint;
use dcoach_agent::preset::cartpole;
use libfuzzer_sys::fuzz_target;
use std::sync::Mutex;

static LEARNER: Mutex<Option<Box<cartpole::Learner>>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let (reseal, mut b) = dcoach_fuzz::mode(data);
    if reseal {
        dcoach_fuzz::reseal_checkpoint(&mut b);
    }
    if let Ok(i) = checkpoint::inspect(&b) {
        let mut p = vec![0f32; i.preset.params()];
        let _ = checkpoint::read_policy(&b, &mut p);
        let _ = format!(
            "{:?} {:?}",
            i.preset,
            &i.config.label_low_slack[..i.preset.a as usize]
        );
    }
    let mut g = LEARNER.lock().unwrap();
    let l = g.get_or_insert_with(|| Box::new(cartpole::Learner::new(cartpole::config(), 0)));
    if checkpoint::restore(&b, "cartpole", &mut **l).is_ok() {
        assert!(l.policy.params().iter().all(|v| v.is_finite()));
        let mut a = [0f32; 1];
        l.act(&[0.1, 0.0, -0.1, 0.0], &mut a);
    }
});
