//! `dcoach teach` in a real X11 window under Xvfb: held arrow keys sent with
//! xdotool reach the learner, a screenshot shows the simulation and the HUD,
//! and Esc quits with a checkpoint. Needs Xvfb, xdotool and ImageMagick's
//! `import` (`bash scripts/setup.sh` installs them).

use dcoach_agent::checkpoint;
use dcoach_agent::encoder::EncoderWeights;
use dcoach_agent::model::{self, ModelKind, Shape};
use dcoach_agent::preset::car_racing;
use dcoach_agent::rgb96_observer::load_pixel_policy;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

// Window layout (host-tools/src/teach/view.rs).
const WIN_W: usize = 840;
const WIN_H: usize = 600;
const PANEL_X: usize = 600;
const PANEL_BG: [u8; 3] = [22, 26, 38];
const ARROW_ON: [u8; 3] = [255, 214, 0];
const ARROW_OFF: [u8; 3] = [64, 68, 84];
const ARROWS: (usize, usize) = (PANEL_X + 120, 452);
const ARROW_PROBE: usize = 14 + 30 / 3;

fn need(tool: &str) {
    let ok = Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {tool}"))
        .stdout(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{tool} is missing: run `bash scripts/setup.sh` (installs xvfb, xdotool, imagemagick)"
    );
}

struct Xvfb {
    child: Child,
    display: String,
    // Kept open: Xvfb must not get SIGPIPE on its stdout.
    _out: std::process::ChildStdout,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_xvfb() -> Xvfb {
    need("Xvfb");
    need("xdotool");
    need("import");
    // Xvfb picks a free display itself and writes its number to stdout.
    let mut child = Command::new("Xvfb")
        .args([
            "-displayfd",
            "1",
            "-screen",
            "0",
            "1024x768x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start Xvfb");
    let mut out = child.stdout.take().unwrap();
    let mut num = String::new();
    let mut byte = [0u8; 1];
    use std::io::Read;
    while out.read(&mut byte).unwrap_or(0) == 1 && byte[0] != b'\n' {
        num.push(byte[0] as char);
    }
    let n: u32 = num.trim().parse().expect("Xvfb did not report its display");
    // Ready when a client can connect.
    let t0 = Instant::now();
    while !Command::new("xdotool")
        .arg("getdisplaygeometry")
        .env("DISPLAY", format!(":{n}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "Xvfb :{n} accepts no client"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    Xvfb {
        child,
        display: format!(":{n}"),
        _out: out,
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .output()
        .expect("run xdotool");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// Waits for the window titled `title`; returns its id, or the exit status
/// if the program ended first.
fn wait_window(display: &str, title: &str, app: &mut Child) -> Result<String, ExitStatus> {
    let t0 = Instant::now();
    loop {
        let id = xdotool(display, &["search", "--name", title]);
        if let Some(first) = id.lines().next() {
            return Ok(first.to_string());
        }
        if let Some(status) = app.try_wait().unwrap() {
            return Err(status);
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no window \"{title}\""
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A screenshot of window `id` as (width, height, RGB bytes).
fn screenshot(display: &str, id: &str, save_png: &Path) -> (usize, usize, Vec<u8>) {
    let ppm = save_png.with_extension("ppm");
    let st = Command::new("import")
        .args(["-window", id, "-depth", "8"])
        .arg(format!("ppm:{}", ppm.display()))
        .env("DISPLAY", display)
        .status()
        .expect("run import");
    assert!(st.success(), "import failed");
    let bytes = std::fs::read(&ppm).unwrap();
    // P6 header: magic, width, height, maxval, then one whitespace byte.
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        let s = i;
        while !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&bytes[s..i]).to_string());
    }
    assert_eq!(fields[0], "P6");
    assert_eq!(fields[3], "255");
    let w: usize = fields[1].parse().unwrap();
    let h: usize = fields[2].parse().unwrap();
    let data = bytes[i + 1..i + 1 + w * h * 3].to_vec();
    let _ = Command::new("convert")
        .arg(&ppm)
        .arg(save_png)
        .env("DISPLAY", display)
        .status();
    (w, h, data)
}

fn px(img: &(usize, usize, Vec<u8>), x: usize, y: usize) -> [u8; 3] {
    let i = (y * img.0 + x) * 3;
    [img.2[i], img.2[i + 1], img.2[i + 2]]
}

fn count(img: &(usize, usize, Vec<u8>), x0: usize, x1: usize, f: impl Fn([u8; 3]) -> bool) -> f64 {
    let mut n = 0usize;
    for y in 0..img.1 {
        for x in x0..x1 {
            if f(px(img, x, y)) {
                n += 1;
            }
        }
    }
    n as f64 / ((x1 - x0) * img.1) as f64
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Session {
    app: Child,
    id: String,
    dir: PathBuf,
}

fn start_teach(x: &Xvfb, env: &str, dir: &Path, extra: &[&Path]) -> Session {
    let mut app = spawn_teach(x, env, dir, extra);
    match wait_window(&x.display, "dcoach teach", &mut app) {
        Ok(id) => {
            xdotool(&x.display, &["windowfocus", "--sync", &id]);
            Session {
                app,
                id,
                dir: dir.to_path_buf(),
            }
        }
        Err(status) => {
            let err = std::fs::read_to_string(dir.join("stderr.txt")).unwrap_or_default();
            panic!("dcoach teach exited before showing its window: {status}: {err}");
        }
    }
}

fn spawn_teach(x: &Xvfb, env: &str, dir: &Path, extra: &[&Path]) -> Child {
    let stdout = std::fs::File::create(dir.join("stdout.txt")).unwrap();
    let stderr = std::fs::File::create(dir.join("stderr.txt")).unwrap();
    Command::new(env!("CARGO_BIN_EXE_dcoach"))
        .args(["teach", "--env", env, "--seed", "3"])
        .arg("--save")
        .arg(dir.join("policy.dcm"))
        .arg("--checkpoint-dir")
        .arg(dir.join("checkpoints"))
        .arg("--log")
        .arg(dir.join("log"))
        .arg("--summary")
        .arg(dir.join("summary.json"))
        .args(extra)
        .env("DISPLAY", &x.display)
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .expect("start dcoach teach")
}

fn quit(x: &Xvfb, s: &mut Session) -> Value {
    xdotool(&x.display, &["key", "Escape"]);
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = s.app.try_wait().unwrap() {
            break st;
        }
        if t0.elapsed() > Duration::from_secs(30) {
            let _ = s.app.kill();
            panic!("dcoach teach did not quit on Esc");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let err = std::fs::read_to_string(s.dir.join("stderr.txt")).unwrap();
    assert!(status.success(), "dcoach teach failed: {err}");
    let text = std::fs::read_to_string(s.dir.join("summary.json")).expect("summary written");
    let sum: Value = serde_json::from_str(&text).unwrap();
    // The robot's session machinery: a whole-learner checkpoint at the end
    // (and on S), and a log record per tick.
    let sess = &sum["session"];
    assert!(sess["checkpoints_written"].as_u64().unwrap() >= 1, "{sess}");
    let last = PathBuf::from(sess["last_checkpoint"].as_str().expect("a checkpoint"));
    let info = checkpoint::inspect(&std::fs::read(&last).unwrap()).expect("checkpoint valid");
    assert_eq!(
        info.meta.tick,
        sum["ticks"].as_u64().unwrap(),
        "checkpoint at the last tick"
    );
    assert!(sess["log_records"].as_u64().unwrap() >= sum["ticks"].as_u64().unwrap());
    assert_eq!(sess["log_dropped"], 0);
    sum
}

fn load(path: &Path, dims: &[u32]) -> Vec<f32> {
    let shape = Shape::new(ModelKind::Policy, dims);
    let n: usize = dims.windows(2).map(|w| (w[0] * w[1] + w[1]) as usize).sum();
    let mut p = vec![0.0f32; n];
    let bytes = std::fs::read(path).expect("checkpoint written");
    model::read_model(&bytes, &shape, &mut p).expect("checkpoint loads");
    p
}

/// One window test at a time: each measures a real-time session.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn car_racing_in_a_window_learns_from_held_arrows() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let x = start_xvfb();
    let dir = out_dir("teach-car-racing");
    // A frozen encoder file with fixed pseudo-random weights (a trained one
    // comes from `dcoach train-encoder`; any weights exercise the pipeline).
    let enc_path = dir.join("encoder.dcm");
    let mut w = vec![0.0f32; EncoderWeights::PARAMS];
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    for v in w.iter_mut() {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *v = ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.6;
    }
    let shape = EncoderWeights::shape();
    let mut bytes = vec![0u8; shape.file_len(w.len())];
    let n = model::write_model(&shape, &w, &mut bytes).unwrap();
    std::fs::write(&enc_path, &bytes[..n]).unwrap();
    let mut s = start_teach(
        &x,
        "car-racing",
        &dir,
        &[Path::new("--encoder"), enc_path.as_path()],
    );
    std::thread::sleep(Duration::from_secs(2));
    // The world waits for Enter, as the robot for START.
    xdotool(&x.display, &["key", "Return"]);
    std::thread::sleep(Duration::from_secs(1));
    // Hold Right (steer right under the coupled mapping) for 3 s.
    xdotool(&x.display, &["keydown", "Right"]);
    std::thread::sleep(Duration::from_millis(1500));
    let img = screenshot(&x.display, &s.id, &dir.join("car-racing.png"));
    std::thread::sleep(Duration::from_millis(1500));
    xdotool(&x.display, &["keyup", "Right"]);
    // S saves a checkpoint mid-run.
    xdotool(&x.display, &["key", "s"]);
    std::thread::sleep(Duration::from_millis(800));
    let sum = quit(&x, &mut s);

    // Corrections reached the learner: 3 s of held Right (about 60 ticks at
    // 20.5 Hz; fewer when the machine is loaded, never more than 3.5 s' worth).
    let corr = sum["learner"]["corrections"].as_u64().unwrap();
    let single = sum["learner"]["single_updates"].as_u64().unwrap();
    assert!(
        (5..=100).contains(&corr),
        "corrections seen by the learner: {corr} (expected ~60 from 3 s of Right plus a screenshot)"
    );
    assert_eq!(single, corr, "one single-pair update per correction");
    assert!(sum["learner"]["batch_updates"].as_u64().unwrap() > 0);
    assert_eq!(sum["stop"], "quit");
    assert_eq!(sum["checkpoint_requests"], 1);
    assert!(
        sum["session"]["checkpoints_written"].as_u64().unwrap() >= 2,
        "S and Esc"
    );
    assert_eq!(sum["allocations_during_ticks"], 0);
    assert!(
        sum["ticks"].as_u64().unwrap() > corr,
        "ticks without corrections too"
    );
    let out = std::fs::read_to_string(dir.join("stdout.txt")).unwrap();
    assert!(
        out.lines().any(|l| l.starts_with("episode    0  minute")),
        "no episode line in: {out}"
    );
    let err = std::fs::read_to_string(dir.join("stderr.txt")).unwrap();
    assert!(err.contains("saved checkpoint"), "S did not save: {err}");
    // The checkpoint is the robot's pixel-policy bundle for the Car Racing
    // preset: it loads with the robot's loader, encoder included.
    let mut p = vec![0.0f32; car_racing::Policy::PARAMS];
    let (enc, deployment) =
        load_pixel_policy(&dir.join("policy.dcm"), &car_racing::shape(), &mut p)
            .expect("checkpoint loads as a pixel policy");
    assert_eq!(deployment, dcoach_agent::model::Deployment::Alone);
    assert_eq!(enc.params(), &w[..], "the bundle carries the encoder");
    assert!(p.iter().all(|v| v.is_finite()));
    assert!(p.iter().any(|v| *v != 0.0));
    assert_eq!(
        sum["checkpoint_format"],
        "pixel-policy bundle (encoder + head)"
    );

    // The screenshot: the sim on the left, the HUD on the right.
    assert_eq!((img.0, img.1), (WIN_W, WIN_H), "window size");
    assert_eq!(px(&img, PANEL_X + 3, 3), PANEL_BG);
    assert_eq!(px(&img, WIN_W - 3, WIN_H / 2), PANEL_BG);
    let (ax, ay) = ARROWS;
    assert_eq!(px(&img, ax + ARROW_PROBE, ay), ARROW_ON, "right arrow lit");
    assert_eq!(px(&img, ax - ARROW_PROBE, ay), ARROW_OFF, "left arrow dark");
    assert_eq!(px(&img, ax, ay - ARROW_PROBE), ARROW_OFF, "up arrow dark");
    let grass = count(&img, 0, PANEL_X, |[r, g, b]| {
        g as i32 > r as i32 + 60 && g as i32 > b as i32 + 60
    });
    let road = count(&img, 0, PANEL_X, |[r, g, b]| {
        r.abs_diff(g) < 8 && g.abs_diff(b) < 8 && (95..=120).contains(&r)
    });
    let red = count(&img, 0, PANEL_X, |[r, g, b]| r > 180 && g < 40 && b < 40);
    assert!(grass > 0.10, "grass fraction {grass}");
    assert!(road > 0.03, "road fraction {road}");
    assert!(red > 0.0005, "car (red) fraction {red}");
    // HUD text is drawn (white pixels in the panel).
    let white = count(&img, PANEL_X, WIN_W, |p| p == [255, 255, 255]);
    assert!(white > 0.005, "HUD text fraction {white}");
}

#[test]
fn cart_pole_in_a_window() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let x = start_xvfb();
    let dir = out_dir("teach-cartpole");
    // Untrained Cart-Pole episodes end within a second: start each at once.
    let mut s = start_teach(&x, "cartpole", &dir, &[Path::new("--no-wait")]);
    std::thread::sleep(Duration::from_secs(2));
    xdotool(&x.display, &["keydown", "Left"]);
    std::thread::sleep(Duration::from_millis(1000));
    let img = screenshot(&x.display, &s.id, &dir.join("cartpole.png"));
    xdotool(&x.display, &["keyup", "Left"]);
    // P pauses learning: corrections after it do not reach the learner.
    xdotool(&x.display, &["key", "p"]);
    std::thread::sleep(Duration::from_millis(300));
    xdotool(&x.display, &["keydown", "Right"]);
    std::thread::sleep(Duration::from_millis(1000));
    let paused = screenshot(&x.display, &s.id, &dir.join("cartpole-paused.png"));
    xdotool(&x.display, &["keyup", "Right"]);
    let sum = quit(&x, &mut s);
    let learner = sum["learner"]["corrections"].as_u64().unwrap();
    let all = sum["corrections"].as_u64().unwrap();
    assert!((3..=60).contains(&learner), "learner corrections {learner}");
    assert!(
        all >= learner + 3,
        "corrections while paused must not reach the learner: {all} held, {learner} learned"
    );
    load(&dir.join("policy.dcm"), &[4, 64, 64, 1]);

    assert_eq!((img.0, img.1), (WIN_W, WIN_H));
    assert_eq!(px(&img, 5, 5), [255, 255, 255], "white background");
    let pole = count(&img, 0, PANEL_X, |p| p == [202, 152, 101]);
    let cart = count(&img, 0, PANEL_X, |p| p == [0, 0, 0]);
    assert!(pole > 0.002, "pole fraction {pole}");
    assert!(cart > 0.003, "cart fraction {cart}");
    let (ax, ay) = ARROWS;
    assert_eq!(px(&img, ax - ARROW_PROBE, ay), ARROW_ON, "left arrow lit");
    assert_eq!(
        px(&img, ax + ARROW_PROBE, ay),
        ARROW_OFF,
        "right arrow dark"
    );
    assert_eq!(
        px(&paused, ax + ARROW_PROBE, ay),
        ARROW_ON,
        "right arrow lit"
    );
    // "PAUSED" is drawn in red in the panel.
    let red = count(&paused, PANEL_X, WIN_W, |p| p == [240, 80, 80]);
    assert!(red > 0.001, "no red PAUSED text ({red})");
    let red_before = count(&img, PANEL_X, WIN_W, |p| p == [240, 80, 80]);
    assert_eq!(red_before, 0.0, "PAUSED shown while learning");
}

#[test]
fn duckie_in_a_window() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let x = start_xvfb();
    let dir = out_dir("teach-duckie");
    let mut s = start_teach(&x, "duckie", &dir, &[]);
    std::thread::sleep(Duration::from_secs(2));
    // Held still until Enter: the panel says so, and Up held now teaches nothing.
    xdotool(&x.display, &["keydown", "Up"]);
    std::thread::sleep(Duration::from_millis(700));
    let waiting = screenshot(&x.display, &s.id, &dir.join("duckie-waiting.png"));
    xdotool(&x.display, &["key", "Return"]);
    // Up = speed + (decoupled over speed, steer).
    std::thread::sleep(Duration::from_millis(1000));
    let img = screenshot(&x.display, &s.id, &dir.join("duckie.png"));
    xdotool(&x.display, &["keyup", "Up"]);
    let sum = quit(&x, &mut s);
    // The log: the ticks before Enter held the motors and taught nothing;
    // then the robot drove and learnt.
    let log = dcoach_agent::session_log::SessionLog::open(&dir.join("log")).unwrap();
    let ticks: Vec<_> = log.ticks().collect();
    let held = ticks
        .iter()
        .take_while(|t| t.flags & dcoach_agent::session_log::flags::ESTOPPED != 0)
        .count();
    assert!(held >= 20, "{held} ticks held before Enter");
    assert!(ticks[..held].iter().all(|t| !t.learned()));
    assert!(
        ticks[held..].iter().any(|t| t.learned()),
        "nothing learnt after Enter"
    );
    // "WAITING ... ENTER" in yellow on the learning row (y 146, scale 2).
    let mut yellow = 0;
    for y in 146..162 {
        for x in PANEL_X + 120..PANEL_X + 230 {
            yellow += usize::from(px(&waiting, x, y) == ARROW_ON);
        }
    }
    assert!(
        yellow > 20,
        "ENTER on the panel while waiting: {yellow} yellow pixels"
    );
    let corr = sum["learner"]["corrections"].as_u64().unwrap();
    assert!((5..=80).contains(&corr), "learner corrections {corr}");
    // The robot's Duckie pixel policy: its built-in encoder + the head.
    let mut p = vec![0.0f32; dcoach_agent::duckie::Policy::PARAMS];
    let (enc, _) = load_pixel_policy(
        &dir.join("policy.dcm"),
        &dcoach_agent::duckie::shape(),
        &mut p,
    )
    .expect("a Duckie pixel policy");
    let shipped = dcoach_agent::desk::duckie::shipped_encoder().unwrap();
    assert_eq!(enc.params(), shipped.params());

    assert_eq!((img.0, img.1), (WIN_W, WIN_H));
    let (ax, ay) = ARROWS;
    assert_eq!(px(&img, ax, ay - ARROW_PROBE), ARROW_ON, "up arrow lit");
    assert_eq!(px(&img, ax, ay + ARROW_PROBE), ARROW_OFF, "down arrow dark");
    // The camera view: gray levels, not one flat colour.
    let mut levels = [false; 256];
    for y in 0..WIN_H {
        for x in 0..PANEL_X {
            let [r, g, b] = px(&img, x, y);
            if r == g && g == b {
                levels[r as usize] = true;
            }
        }
    }
    let n = levels.iter().filter(|l| **l).count();
    assert!(n >= 8, "the camera view shows only {n} gray levels");
}
