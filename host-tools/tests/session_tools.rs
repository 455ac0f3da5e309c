//! `dcoach deploy`, `replay`, `inspect`, `log export` and `plot` on real files.

use dcoach_agent::desk::{self, DeskOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

const DCOACH: &str = env!("CARGO_BIN_EXE_dcoach");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-tools-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(DCOACH).args(args).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn desk_run(dir: &Path, minutes: f64) -> desk::DeskResult {
    let mut o = DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            eval_episodes: 0,
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes,
            seed: 4,
            print_episodes: false,
            ..Default::default()
        },
        ..DeskOptions::default()
    };
    o.session.opts.checkpoint_dir = Some(dir.join("ck"));
    o.session.opts.log_dir = Some(dir.join("log"));
    desk::run(&o).unwrap()
}

#[test]
fn replay_inspect_export_and_plot_a_desk_session() {
    let d = tmp("session");
    let r = desk_run(&d, 3.0);
    let ck = dcoach_agent::session::list_checkpoints(&d.join("ck")).unwrap()[0]
        .1
        .clone();
    let ck_s = ck.to_str().unwrap();
    let log = d.join("log");
    let log_s = log.to_str().unwrap();
    let (ok, out, err) = run(&["replay", log_s, "--checkpoint", ck_s]);
    assert!(ok, "{out}{err}");
    assert!(out.contains("replay: EXACT"), "{out}");
    assert!(
        out.contains(&format!("weights_sha256 {}", r.weights_sha256)),
        "{out}"
    );
    assert!(out.contains("identical bit for bit"), "{out}");
    let (ok, out, _) = run(&["inspect", ck_s]);
    assert!(ok);
    assert!(
        out.contains("preset \"cartpole\" (policy 4-64-64-1, buffer K 200)"),
        "{out}"
    );
    assert!(out.contains("tick 4050"), "{out}");
    assert!(
        out.contains("dcoach checkpoint, format 9 (valid")
            && out.contains("mini-batch steps: inline")
            && out.contains("twins in the immediate step from step 0")
            && out.contains("labels down to [0.0] below the lower bounds, 1 head(s)"),
        "{out}"
    );
    assert!(
        out.contains(&format!("params_sha256 {}", r.weights_sha256)),
        "{out}"
    );
    let (ok, out, _) = run(&["inspect", log_s]);
    assert!(ok);
    assert!(out.contains("4050 ticks (0..4049)"), "{out}");
    // A damaged checkpoint is refused with the reason.
    let mut b = std::fs::read(&ck).unwrap();
    b[200] ^= 1;
    let bad = d.join("bad.dck");
    std::fs::write(&bad, &b).unwrap();
    let (ok, _, err) = run(&["inspect", bad.to_str().unwrap()]);
    assert!(
        !ok && err.contains("checkpoint is damaged: checksum"),
        "{err}"
    );
    // Export: one CSV row per tick, JSON lines for every record.
    let csv = d.join("t.csv");
    let (ok, _, err) = run(&[
        "log",
        "export",
        log_s,
        "--csv",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("t,time_s,s0,s1,s2,s3,a0,h0,held"));
    assert_eq!(lines.count(), 4050);
    let jl = d.join("t.jsonl");
    let (ok, _, _) = run(&[
        "log",
        "export",
        log_s,
        "--jsonl",
        "--out",
        jl.to_str().unwrap(),
    ]);
    assert!(ok);
    let kinds: Vec<String> = std::fs::read_to_string(&jl)
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["kind"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(kinds.first().map(String::as_str), Some("start"));
    assert_eq!(kinds.last().map(String::as_str), Some("end"));
    assert_eq!(kinds.iter().filter(|k| *k == "tick").count(), 4050);
    assert_eq!(
        kinds.iter().filter(|k| *k == "episode").count(),
        r.report.episodes.len()
    );
    // Plot: a PNG of the requested size with both series drawn.
    let png = d.join("curve.png");
    let (ok, out, err) = run(&["plot", log_s, "--out", png.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("3 minutes"), "{out}");
    // The run's line, and the policy alone at minutes 0, 1, 2 and 3.
    assert!(out.contains("cartpole, seed 4"), "{out}");
    assert!(out.contains("4 scores of the policy alone"), "{out}");
    let curve = r.summary["alone"]["curve"].as_array().unwrap();
    let minutes: Vec<f64> = curve
        .iter()
        .map(|p| p["minute"].as_f64().unwrap())
        .collect();
    assert_eq!(minutes, [0.0, 1.0, 2.0, 3.0]);
    assert_eq!(kinds.iter().filter(|k| *k == "score").count(), 4);
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut rd = dec.read_info().unwrap();
    let mut px = vec![0; rd.output_buffer_size().unwrap()];
    rd.next_frame(&mut px).unwrap();
    assert_eq!((rd.info().width, rd.info().height), (960, 640));
    let blue = px.chunks(3).filter(|p| p == &[150, 180, 230]).count();
    let red = px.chunks(3).filter(|p| p == &[200, 40, 40]).count();
    let orange = px.chunks(3).filter(|p| p == &[220, 110, 30]).count();
    assert!(
        blue > 200 && red > 200 && orange > 200,
        "blue {blue} red {red} orange {orange}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn plot_draws_a_run_folder_from_its_summary() {
    let d = tmp("runfolder");
    let mut o = DeskOptions {
        run: dcoach_agent::desk::RunOptions {
            minutes: 2.0,
            seed: 6,
            print_episodes: false,
            summary: Some(d.join("summary.json")),
            ..Default::default()
        },
        ..DeskOptions::default()
    };
    o.world.eval_episodes = 1;
    let r = desk::run(&o).unwrap();
    let finished = r.report.episodes.iter().filter(|e| e.end.is_some()).count();
    let png = d.join("c.png");
    let (ok, out, err) = run(&["plot", d.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("cartpole, seed 6"), "{out}");
    assert!(
        out.contains(&format!("{finished} taught episodes")),
        "{out}"
    );
    assert!(out.contains("3 scores of the policy alone"), "{out}");
    assert!(png.is_file());
    // Not a summary: said so, by name.
    std::fs::write(d.join("x.json"), "[1, 2]").unwrap();
    let (ok, _, err) = run(&[
        "plot",
        d.join("x.json").to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("x.json") && err.contains("episodes"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

fn sh(cmd: &str, root: &Path) -> (bool, String) {
    let o = Command::new("sh")
        .arg("-c")
        .arg(cmd)
        .env("ROOT", root)
        .output()
        .unwrap();
    (
        o.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

#[test]
fn deploy_bundle_installs_into_a_versioned_layout_and_rolls_back() {
    let d = tmp("deploy");
    let fake_bin = d.join("dcoach-robot");
    std::fs::write(&fake_bin, "#!/bin/sh\necho robot\n").unwrap();
    std::fs::write(d.join("robot.toml"), "[robot]\nmodel = \"DB21\"\n").unwrap();
    std::fs::write(d.join("enc.dcm"), b"DCOACHMD").unwrap();
    let out_dir = d.join("out");
    let mut tarballs = Vec::new();
    for v in ["1.0.0", "1.1.0"] {
        let (ok, out, err) = run(&[
            "deploy",
            "--host",
            "duckie@db21.local",
            "--dry-run",
            "--version",
            v,
            "--binary",
            fake_bin.to_str().unwrap(),
            "--config",
            d.join("robot.toml").to_str().unwrap(),
            "--encoder",
            d.join("enc.dcm").to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(ok, "{out}{err}");
        let tb = out_dir.join(format!("dcoach-{v}-aarch64-unknown-linux-musl.tar.gz"));
        assert!(out.contains(&format!("bundle: {}", tb.display())), "{out}");
        assert!(out.contains(&format!(
            "would run: scp -o BatchMode=yes -o ConnectTimeout=10 {} duckie@db21.local:/tmp/dcoach-{v}-aarch64-unknown-linux-musl.tar.gz",
            tb.display()
        )), "{out}");
        assert!(out.contains(&format!("would run: ssh -o BatchMode=yes -o ConnectTimeout=10 duckie@db21.local 'set -e; cd /tmp && rm -rf dcoach-{v} && tar -xzf dcoach-{v}-aarch64-unknown-linux-musl.tar.gz && sudo ./dcoach-{v}/install.sh")), "{out}");
        tarballs.push(tb);
    }
    let listing = Command::new("tar")
        .arg("-tzf")
        .arg(&tarballs[0])
        .output()
        .unwrap();
    let mut names: Vec<String> = String::from_utf8_lossy(&listing.stdout)
        .lines()
        .filter(|l| !l.ends_with('/'))
        .map(String::from)
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "dcoach-1.0.0/MANIFEST.sha256",
            "dcoach-1.0.0/VERSION",
            "dcoach-1.0.0/bin/dcoach-robot",
            "dcoach-1.0.0/config/robot.toml",
            "dcoach-1.0.0/docker-run.sh",
            "dcoach-1.0.0/install.sh",
            "dcoach-1.0.0/models/encoder.dcm",
            "dcoach-1.0.0/rollback.sh",
            "dcoach-1.0.0/systemd/dcoach-robot.service",
        ]
    );
    // Install both into a temporary root with the robot's own scripts.
    let root = d.join("root");
    for (tb, v) in tarballs.iter().zip(["1.0.0", "1.1.0"]) {
        let x = d.join(format!("x-{v}"));
        std::fs::create_dir_all(&x).unwrap();
        assert!(Command::new("tar")
            .arg("-xzf")
            .arg(tb)
            .arg("-C")
            .arg(&x)
            .status()
            .unwrap()
            .success());
        let (ok, out) = sh(&format!("{}/dcoach-{v}/install.sh", x.display()), &root);
        assert!(ok, "{out}");
        assert!(out.contains(&format!("installed {v}")), "{out}");
    }
    let base = root.join("opt/dcoach");
    let link = |n: &str| {
        std::fs::read_link(base.join(n))
            .unwrap()
            .display()
            .to_string()
    };
    assert_eq!(link("current"), "releases/1.1.0");
    assert_eq!(link("previous"), "releases/1.0.0");
    for f in [
        "bin/dcoach-robot",
        "config/robot.toml",
        "models/encoder.dcm",
        "rollback.sh",
    ] {
        assert!(base.join("current").join(f).exists(), "{f}");
    }
    assert!(root.join("var/lib/dcoach/checkpoints").is_dir());
    assert!(root.join("var/lib/dcoach/logs").is_dir());
    let unit =
        std::fs::read_to_string(root.join("etc/systemd/system/dcoach-robot.service")).unwrap();
    assert!(unit.contains("ExecStart=/opt/dcoach/current/bin/dcoach-robot --config /opt/dcoach/current/config/robot.toml --checkpoint-dir /var/lib/dcoach/checkpoints"), "{unit}");
    assert!(unit.contains("KillSignal=SIGTERM"));
    let docker = std::fs::read_to_string(base.join("current/docker-run.sh")).unwrap();
    assert!(
        docker.contains("--privileged --network host")
            && docker.contains("-v /var/lib/dcoach:/var/lib/dcoach")
    );
    let out = Command::new(base.join("current/bin/dcoach-robot"))
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout), "robot\n");
    // Rollback is one command, and running it again rolls forward.
    let (ok, out) = sh(&format!("{}/current/rollback.sh", base.display()), &root);
    assert!(
        ok && out.contains("rolled back to 1.0.0 (was 1.1.0)"),
        "{out}"
    );
    assert_eq!(link("current"), "releases/1.0.0");
    assert_eq!(link("previous"), "releases/1.1.0");
    let (ok, _) = sh(&format!("{}/current/rollback.sh", base.display()), &root);
    assert!(ok);
    assert_eq!(link("current"), "releases/1.1.0");
    // A damaged bundle is refused before anything changes.
    let x = d.join("x-1.0.0/dcoach-1.0.0");
    std::fs::write(x.join("config/robot.toml"), "tampered").unwrap();
    let (ok, out) = sh(&format!("{}/install.sh", x.display()), &root);
    assert!(!ok && out.contains("bundle damaged"), "{out}");
    assert_eq!(link("current"), "releases/1.1.0");
    // The rollback command over ssh, printed.
    let (ok, out, _) = run(&[
        "deploy",
        "--host",
        "duckie@db21.local",
        "--rollback",
        "--dry-run",
    ]);
    assert!(ok);
    assert!(out.contains("would run: ssh -o BatchMode=yes -o ConnectTimeout=10 duckie@db21.local 'sudo /opt/dcoach/current/rollback.sh'"), "{out}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_scores_slower_and_easing_teachers_and_refuses_bad_values() {
    let d = tmp("eval-teacher");
    let mean = |extra: &[&str], name: &str| -> f64 {
        let j = d.join(name);
        let j = j.to_str().unwrap();
        let mut args = vec!["eval", "--env", "car-racing", "--tracks", "3", "--json", j];
        args.extend_from_slice(extra);
        let (ok, out, err) = run(&args);
        assert!(ok, "{out}{err}");
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(j).unwrap()).unwrap();
        v["mean"].as_f64().unwrap()
    };
    let fast = mean(&[], "default.json");
    let slow = mean(&["--teacher-lateral-accel", "150"], "slow.json");
    // Slower in bends: every lap takes more steps, each step costs 0.1.
    assert!(fast > 900.0 && slow > 880.0 && slow < fast, "{fast} {slow}");
    let eased = mean(&["--teacher-gas-gain", "0.1"], "eased.json");
    // Easing off the gas near the target changes the laps, and barely.
    assert!(
        eased != fast && (eased - fast).abs() < 15.0,
        "{fast} {eased}"
    );
    let (ok, _, err) = run(&["eval", "--env", "car-racing", "--teacher-gas-gain=-1"]);
    assert!(!ok && err.contains("is not zero or positive"), "{err}");
    // Slowing only for bends within 20 m: faster laps.
    let near = mean(
        &[
            "--teacher-lateral-accel",
            "150",
            "--teacher-horizon-max",
            "20",
        ],
        "near.json",
    );
    assert!(near > slow, "{slow} {near}");
    let (ok, _, err) = run(&["eval", "--env", "car-racing", "--teacher-horizon-max=-1"]);
    assert!(
        !ok && err.contains("--teacher-horizon-max: -1 m is not zero or positive"),
        "{err}"
    );
    let (ok, _, err) = run(&[
        "eval",
        "--env",
        "car-racing",
        "--teacher-lateral-accel",
        "0",
    ]);
    assert!(!ok && err.contains("is not positive"), "{err}");
    std::fs::remove_dir_all(&d).ok();
}

/// `dcoach eval --policy` drives a bundle as it records (made symmetric or
/// the network alone), and `--network-alone` / `--symmetric` override it.
#[test]
fn eval_drives_a_pixel_policy_as_its_file_records() {
    use dcoach_agent::encoder::EncoderWeights;
    use dcoach_agent::model::{self, Deployment};
    use dcoach_agent::preset::car_racing;
    let d = tmp("eval-policy");
    let enc_path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/encoder-car-racing.dcm"
    );
    let enc = dcoach_agent::rgb96_observer::load_encoder(Path::new(enc_path)).unwrap();
    // An untrained head biased to steer right at full gas: alone it circles,
    // made symmetric its steering cancels and it drives ahead.
    let mut head = std::thread::Builder::new()
        .stack_size(dcoach_agent::learner::LEARNER_STACK)
        .spawn(|| {
            car_racing::Learner::new(car_racing::refined(), 3)
                .policy
                .params()
                .to_vec()
        })
        .unwrap()
        .join()
        .unwrap();
    let k = head.len() - 3; // the output layer's biases: steer, gas, brake
    head[k..].copy_from_slice(&[0.8, 2.0, -2.0]);
    let (es, ps) = (EncoderWeights::shape(), car_racing::shape());
    let write = |name: &str, dep: Deployment| {
        let mut buf =
            vec![0u8; model::bundle_len(&es, EncoderWeights::PARAMS, &ps, head.len(), 1, dep)];
        let n = model::write_bundle(&es, enc.params(), &ps, &[&head], dep, &mut buf).unwrap();
        let p = d.join(name);
        std::fs::write(&p, &buf[..n]).unwrap();
        p
    };
    let sym = write("sym.dcm", Deployment::Symmetric);
    let alone = write("alone.dcm", Deployment::Alone);
    let eval = |p: &Path, extra: &[&str], name: &str| -> (serde_json::Value, String) {
        let j = d.join(name);
        let mut args = vec![
            "eval",
            "--env",
            "car-racing",
            "--tracks",
            "2",
            "--policy",
            p.to_str().unwrap(),
            "--json",
            j.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let (ok, out, err) = run(&args);
        assert!(ok, "{out}{err}");
        (
            serde_json::from_slice(&std::fs::read(&j).unwrap()).unwrap(),
            out,
        )
    };
    let (a, out) = eval(&sym, &[], "a.json");
    assert_eq!(
        (a["symmetric"].as_bool(), a["recorded_symmetric"].as_bool()),
        (Some(true), Some(true))
    );
    assert!(out.contains("made symmetric as the file records"), "{out}");
    let (b, out) = eval(&sym, &["--network-alone"], "b.json");
    assert_eq!(b["symmetric"], false);
    assert!(out.contains("network alone (overriding the file)"), "{out}");
    let (c, _) = eval(&alone, &[], "c.json");
    assert_eq!(
        (c["symmetric"].as_bool(), c["recorded_symmetric"].as_bool()),
        (Some(false), Some(false))
    );
    let (e, _) = eval(&alone, &["--symmetric"], "e.json");
    assert_eq!(e["symmetric"], true);
    // Same head: the file's record decides the scores.
    assert_eq!(a["scores"], e["scores"]);
    assert_eq!(b["scores"], c["scores"]);
    assert_ne!(a["scores"], c["scores"]);
    // `dcoach inspect` lists a bundle's parts, the record last.
    let (ok, out, err) = run(&["inspect", sym.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("encoder 64-64-1-3-16-8-4"), "{out}");
    assert!(out.contains("policy 256-300-300-3"), "{out}");
    assert!(
        out.contains("deployment record: driven made left-right symmetric"),
        "{out}"
    );
    assert!(out.contains("a bundle of 3 parts"), "{out}");
    let (ok, out, _) = run(&["inspect", alone.to_str().unwrap()]);
    assert!(
        ok && out.contains("a bundle of 2 parts") && !out.contains("deployment"),
        "{out}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_log_with_a_flipped_byte_in_the_middle_is_read_past_the_damage_and_said_damaged() {
    let d = tmp("damaged-log");
    desk_run(&d, 1.0);
    let seg = std::fs::read_dir(d.join("log"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "dlog"))
        .unwrap();
    let mut bytes = std::fs::read(&seg).unwrap();
    let whole = dcoach_agent::session_log::parse_segment(&bytes).unwrap();
    let ticks = |s: &dcoach_agent::session_log::Segment| {
        s.entries
            .iter()
            .filter(|e| matches!(e, dcoach_agent::session_log::LogEntry::Tick(_)))
            .count()
    };
    let total = ticks(&whole);
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&seg, &bytes).unwrap();
    // Every record but the damaged one still reads, the end record too.
    let back = dcoach_agent::session_log::parse_segment(&bytes).unwrap();
    assert_eq!(ticks(&back), total - 1);
    assert!(back.stopped_early.is_none());
    let log_s = d.join("log").display().to_string();
    let (ok, out, err) = run(&["inspect", &log_s]);
    assert!(ok, "{err}");
    assert!(
        out.contains("DAMAGE: ") && out.contains(" bytes skipped, tick"),
        "{out}"
    );
    assert!(
        out.contains("ended: "),
        "the end record after the damage: {out}"
    );
    assert!(!out.contains("crash"), "{out}");
    // Export writes every record that reads, warns, and fails.
    let csv = d.join("ticks.csv");
    let (ok, _, err) = run(&[
        "log",
        "export",
        &log_s,
        "--csv",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(!ok, "export of a damaged log exits 0");
    assert!(err.contains("damaged at byte"), "{err}");
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count();
    assert_eq!(rows, 1 + total - 1);
    // Replay stops at the damage and does not say EXACT.
    let (ok, out, err) = run(&["replay", &log_s]);
    assert!(!ok, "{out}");
    assert!(!out.contains("replay: EXACT"), "{out}");
    assert!(out.contains("DAMAGED: "), "{out}");
    assert!(err.contains("NOT EXACT"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn eval_names_a_plain_policy_or_a_lone_encoder_given_as_a_pixel_policy() {
    use dcoach_agent::model::write_model;
    use dcoach_agent::preset::cartpole;
    let d = tmp("not-a-bundle");
    let shape = cartpole::shape();
    let mut plain = vec![0u8; shape.file_len(cartpole::Policy::PARAMS)];
    write_model(&shape, &vec![0.01; cartpole::Policy::PARAMS], &mut plain).unwrap();
    let plain_path = d.join("plain.dcm");
    std::fs::write(&plain_path, &plain).unwrap();
    let enc = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/encoder-car-racing.dcm");
    for (file, want) in [
        (
            plain_path.as_path(),
            "a whole model of its own (policy 4-64-64-1)",
        ),
        (
            enc.as_path(),
            "a whole model of its own (encoder 64-64-1-3-16-8-4)",
        ),
    ] {
        let (ok, _, err) = run(&[
            "eval",
            "--env",
            "car-racing",
            "--policy",
            file.to_str().unwrap(),
            "--tracks",
            "1",
        ]);
        assert!(!ok);
        assert!(err.contains(want), "{err}");
        assert!(!err.contains("truncated"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
