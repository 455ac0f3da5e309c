//! The Duckie lane world through its HAL handles: the lane-following teacher
//! drives every layout, the camera delivers Gray8 frames, the actuator goes
//! through the hardware layer's kinematics.

use dcoach_hw::{
    Actuator, Camera, CorrectionInput, EpisodeEnd, EpisodeMonitor, Kinematics, PixelFormat,
    TeacherSignals,
};
use dcoach_sims::duckie::{
    self, DuckieCamera, DuckieConfig, DuckieMonitor, DuckieTask, DuckieTeacher, DuckieWorld,
    LAYOUTS,
};
use dcoach_sims::FeedbackSettings;
use std::cell::RefCell;

/// Runs the teacher's own action for `episodes` episodes; returns the track fractions.
fn teacher_episodes(
    task: DuckieTask,
    track: usize,
    seed: u64,
    episodes: usize,
) -> Vec<(f64, Option<EpisodeEnd>)> {
    let cfg = DuckieConfig {
        task,
        track: Some(track),
        ..DuckieConfig::default()
    };
    let world = RefCell::new(DuckieWorld::new(cfg, seed));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut act = duckie::actuator(&world, kin);
    let mut mon = DuckieMonitor::new(&world);
    let teacher = DuckieTeacher::new(&world, kin, FeedbackSettings::DUCKIE, seed);
    let mut out = Vec::new();
    while out.len() < episodes {
        let a = {
            let w = world.borrow();
            teacher.follower.action(w.track(), &w.pose, w.s, &kin)
        };
        act.command(&a).unwrap();
        let o = mon.outcome();
        if o.end.is_some() {
            out.push((o.progress, o.end));
            mon.reset().unwrap();
        }
    }
    out
}

#[test]
fn the_teacher_completes_every_layout_in_both_tasks() {
    for task in [DuckieTask::RightLane, DuckieTask::Free] {
        for track in 0..LAYOUTS.len() {
            let eps = teacher_episodes(task, track, 7 + track as u64, 6);
            for (frac, end) in &eps {
                assert_eq!(
                    *end,
                    Some(EpisodeEnd::Completed),
                    "{task:?} track {track}: {eps:?}"
                );
                assert!(*frac >= 0.999);
            }
        }
    }
}

#[test]
fn camera_and_teacher_handles() {
    let world = RefCell::new(DuckieWorld::new(DuckieConfig::default(), 2));
    let mut cam = DuckieCamera::new(&world);
    let f = cam.format();
    assert_eq!((f.width, f.height, f.pixel), (64, 64, PixelFormat::Gray8));
    let mut buf = vec![0u8; f.len()];
    let s1 = cam.capture(&mut buf).unwrap();
    let s2 = cam.capture(&mut buf).unwrap();
    assert_eq!(s2.sequence, s1.sequence + 1);
    assert!(buf.iter().any(|v| *v > 200) && buf.iter().any(|v| *v < 60));
    // A teacher that always speaks: an agent standing still is told to go
    // faster (signal 0), never slower (signal 1).
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let always = FeedbackSettings {
        alpha: 1.0,
        tau: 0.0,
        p_err: 0.0,
        dead_zone: [0.0; dcoach_sims::MAX_DIMS],
    };
    let mut t = DuckieTeacher::new(&world, kin, always, 1);
    let mut sig = TeacherSignals::NONE;
    t.poll(&[0.0, 0.0], &mut sig).unwrap();
    assert!(sig.is_held(0) && !sig.is_held(1), "{sig:?}");
    assert!(t.last_teacher_action[0] > 0.2);
    // Turning hard left while the teacher goes about straight: steer less (signal 3).
    t.poll(&[0.3, 1.0], &mut sig).unwrap();
    assert!(sig.is_held(3) && !sig.is_held(2), "{sig:?}");
    assert_eq!(t.feedback.given, 2);
}

#[test]
fn the_actuator_maps_through_the_kinematics_and_stop_halts() {
    let world = RefCell::new(DuckieWorld::new(
        DuckieConfig {
            track: Some(1),
            ..DuckieConfig::default()
        },
        4,
    ));
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut act = duckie::actuator(&world, kin);
    assert_eq!(act.dim(), 2);
    act.command(&[0.2, 0.1]).unwrap();
    let (l, r) = kin.action_to_wheels(0.2, 0.1);
    assert_eq!(world.borrow().wheels, (l, r));
    assert_eq!(act.last_wheels(), (l, r));
    let p = world.borrow().pose;
    act.stop().unwrap();
    assert_eq!(world.borrow().wheels, (0.0, 0.0));
    assert_eq!(world.borrow().pose, p, "a stopped robot does not move");
}
