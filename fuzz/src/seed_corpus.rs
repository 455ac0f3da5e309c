//! Writes the seed corpora (`fuzz/corpus/TARGET/`) from the product's own
//! writers and shipped files: `cargo run --manifest-path fuzz/Cargo.toml
//! --bin seed-corpus` from the repository root. Each binary seed is written
//! twice, with mode byte 0 (as is) and 1 (checksums recomputed after
//! mutation, `dcoach_fuzz::mode`).

use dcoach_agent::checkpoint::{self, CheckpointMeta};
use dcoach_agent::model::{self, Shape};
use dcoach_agent::preset::cartpole;
use dcoach_agent::runtime::EpisodeRecord;
use dcoach_agent::session_log::{self, kind, TickRow};
use dcoach_hw::joystick::JsEvent;
use dcoach_hw::protocol::{encode_frame, DeviceMessage, Faults, HostMessage, Status, WheelCommand};
use std::path::Path;

fn put(target: &str, name: &str, bytes: &[u8]) {
    let d = Path::new("fuzz/corpus").join(target);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join(name), bytes).unwrap();
}

/// `bytes` as both modes.
fn put_modes(target: &str, name: &str, bytes: &[u8]) {
    for m in [0u8, 1] {
        let mut b = vec![m];
        b.extend_from_slice(bytes);
        put(target, &format!("{name}-{m}"), &b);
    }
}

fn main() {
    // Models: a Cart-Pole policy, the shipped encoder, an encoder + policy bundle.
    let shape = cartpole::shape();
    let params: Vec<f32> = (0..cartpole::Policy::PARAMS)
        .map(|i| (i as f32 * 0.37).sin() * 0.1)
        .collect();
    let mut pol = vec![0u8; shape.file_len(params.len())];
    model::write_model(&shape, &params, &mut pol).unwrap();
    put_modes("model_file", "cartpole-policy", &pol);
    let enc = std::fs::read("models/encoder-duckie.dcm").expect("run from the repository root");
    put_modes("model_file", "encoder-duckie", &enc);
    let mut bundle = enc[..enc.len() - model::ENCODER_RECORD_LEN].to_vec();
    bundle.extend_from_slice(&pol);
    let mut rec = [0u8; 24];
    model::write_model(
        &Shape::new(model::ModelKind::Deployment, &[1]),
        &[],
        &mut rec,
    )
    .unwrap();
    bundle.extend_from_slice(&rec);
    put_modes("model_file", "bundle", &bundle);

    // Checkpoints: a fresh and a taught Cart-Pole learner.
    for (name, steps) in [("fresh", 0u64), ("taught", 300)] {
        let mut l = Box::new(cartpole::Learner::new(cartpole::config(), 1));
        let mut s = [0.1f32, -0.2, 0.05, 0.3];
        for t in 0..steps {
            let mut a = [0.0];
            l.act(&s, &mut a);
            l.learn(t, &s, &a, &[if t % 3 == 0 { 1.0 } else { 0.0 }]);
            s = [s[1], s[2], s[3], -s[0] * 0.9 + 0.01];
        }
        let mut buf = vec![0u8; checkpoint::capacity::<4, 64, 64, 1, 200, 0>()];
        let meta = CheckpointMeta {
            tick: steps,
            ..Default::default()
        };
        let n = checkpoint::write(&*l, "cartpole", &meta, &mut buf).unwrap();
        put_modes("checkpoint", name, &buf[..n]);
    }

    // A session-log segment: start, ticks, an episode, a checkpoint record, the end.
    let mut seg = session_log::segment_header(0, 7).to_vec();
    let mut payload = Vec::new();
    let start = serde_json::json!({"preset": "cartpole", "seed": 1, "start": {"tick": 0}});
    session_log::frame(kind::START, start.to_string().as_bytes(), &mut seg);
    for t in 0..4u64 {
        let row = TickRow::<4, 1> {
            t,
            deadline_ns: t * 44_444_444,
            stamp_ns: t * 44_444_444 + 1000,
            sequence: t as u32,
            held: (t % 2) as u32,
            events: 0,
            flags: session_log::flags::LEARNING
                | if t == 2 {
                    session_log::flags::CORRECTED
                } else {
                    0
                },
            updates: (t == 2) as u8,
            end: 0,
            reward: 1.0,
            prev_work_ns: 1500,
            state: [0.1 * t as f32, 0.0, -0.05, 0.2],
            action: [0.3],
            h: [if t == 2 { 1.0 } else { 0.0 }],
            twin: None,
        };
        payload.clear();
        row.encode(&mut payload);
        session_log::frame(kind::TICK, &payload, &mut seg);
    }
    payload.clear();
    session_log::encode_episode(
        &EpisodeRecord {
            index: 0,
            ret: 4.0,
            steps: 4,
            corrections: 1,
            end_minute: 0.003,
            end: None,
            progress: -1.0,
        },
        &mut payload,
    );
    session_log::frame(kind::EPISODE, &payload, &mut seg);
    session_log::frame(
        kind::CHECKPOINT,
        br#"{"file":"ckpt-00000000.dck","tick":4}"#,
        &mut seg,
    );
    session_log::frame(kind::DROPPED, &3u64.to_le_bytes(), &mut seg);
    session_log::frame(kind::END, br#"{"ticks":4,"weights_sha256":"00"}"#, &mut seg);
    put_modes("session_log", "segment", &seg);

    // .npy: a 2x64x64 frames file as explore writes it.
    let p = std::env::temp_dir().join("dcoach-seed.npy");
    let mut w = dcoach_agent::npy::NpyWriter::create(&p, 2, &[64, 64]).unwrap();
    for k in 0..2 {
        w.push(&[0.25 + 0.5 * k as f32; 64 * 64]).unwrap();
    }
    w.finish().unwrap();
    put("npy", "frames", &std::fs::read(&p).unwrap());

    // robot.toml and the calibration YAML: the shipped files.
    for f in std::fs::read_dir("config").unwrap() {
        let f = f.unwrap().path();
        if f.extension().is_some_and(|x| x == "toml") {
            let name = f.file_stem().unwrap().to_string_lossy().into_owned();
            put("robot_toml", &name, &std::fs::read(&f).unwrap());
        }
    }
    // Recipes as --print-settings writes them, one per world.
    for world in [
        dcoach_agent::desk::World::CartPole,
        dcoach_agent::desk::World::CarRacing,
        dcoach_agent::desk::World::Duckie,
    ] {
        let mut o = dcoach_agent::desk::DeskOptions::default();
        o.world.sim = world;
        let text = dcoach_robot::recipe::to_toml(&dcoach_agent::desk::resolved(&o));
        put("settings_toml", world.name(), text.as_bytes());
    }
    put(
        "calibration_yaml",
        "default",
        &std::fs::read("config/calibrations/kinematics/default.yaml").unwrap(),
    );

    // Serial frames both ways.
    let mut stream = Vec::new();
    let mut buf = [0u8; 64];
    for m in [
        HostMessage::Wheels(WheelCommand::from_fractions(1, 250, 0.5, -0.25)),
        HostMessage::Stop { seq: 2 },
        HostMessage::Heartbeat { seq: 3 },
    ] {
        let n = encode_frame(&m, &mut buf).unwrap();
        stream.extend_from_slice(&buf[..n]);
    }
    let status = DeviceMessage::Status(Status {
        ack_seq: 1,
        faults: Faults(0),
        battery_mv: 7400,
        left: 5000,
        right: -2500,
        rx_errors: 0,
        protocol: dcoach_hw::protocol::PROTOCOL_VERSION,
    });
    let n = encode_frame(&status, &mut buf).unwrap();
    stream.extend_from_slice(&buf[..n]);
    put("serial_frames", "both-ways", &stream);

    // Joystick events: init, sticks, buttons.
    let mut js = Vec::new();
    for ev in [
        JsEvent::axis(1, -20000),
        JsEvent::axis(3, 15000),
        JsEvent::button(0, true),
        JsEvent::button(0, false),
        JsEvent::button(1, true),
        JsEvent::axis(1, 0),
    ] {
        js.extend_from_slice(&ev.to_bytes());
    }
    put("joystick_events", "pad", &js);

    // Camera frames: GREY and YUYV 64x64, packed (the 5 selector bytes first).
    let mut grey = vec![2u8, 0, 0, 1, 0];
    grey.extend((0..64 * 64).map(|i| (i % 251) as u8));
    put("camera_frames", "grey-64", &grey);
    let mut yuyv = vec![1u8, 0, 0, 1, 0];
    yuyv.extend((0..64 * 64 * 2).map(|i| (i % 253) as u8));
    put("camera_frames", "yuyv-64", &yuyv);
    // MJPEG 64x64, 4:2:2 and 4:2:0, as UVC cameras send it.
    for (name, sampling) in [
        ("mjpeg-422", jpeg_encoder::SamplingFactor::R_4_2_2),
        ("mjpeg-420", jpeg_encoder::SamplingFactor::R_4_2_0),
    ] {
        let rgb: Vec<u8> = (0..64 * 64)
            .flat_map(|i| [(i % 64 * 4) as u8, (i / 64 * 4) as u8, 128])
            .collect();
        let mut jpg = vec![0u8, 0, 0, 1, 0];
        let mut enc = jpeg_encoder::Encoder::new(&mut jpg, 80);
        enc.set_sampling_factor(sampling);
        enc.encode(&rgb, 64, 64, jpeg_encoder::ColorType::Rgb)
            .unwrap();
        put("camera_frames", name, &jpg);
    }
    println!("seed corpora written to fuzz/corpus/");
}
