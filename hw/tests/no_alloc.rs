//! The drivers' steady-state paths allocate nothing: a counting global
//! allocator (per thread, so the simulated controller's thread and the test
//! harness do not count) around many ticks of each driver.
#![cfg(all(
    feature = "motors-serial",
    feature = "gamepad",
    feature = "camera-v4l",
    feature = "motors-pca9685"
))]

mod common;

use common::strip_dht;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

#[test]
fn serial_ticks_do_not_allocate() {
    use dcoach_hw::serial::{SerialMotorConfig, SerialMotors};
    use dcoach_hw::sim_controller::{SimControllerOptions, SimMotorController};
    use dcoach_hw::WheelMotors;
    let sim = SimMotorController::start(SimControllerOptions::default()).unwrap();
    let cfg = SerialMotorConfig {
        device: sim.path().to_str().unwrap().into(),
        link_timeout: std::time::Duration::from_secs(30),
        ..Default::default()
    };
    let mut m = SerialMotors::open(cfg).unwrap();
    m.set_wheels(0.1, 0.1).unwrap();
    m.wait_ack(m.last_seq(), std::time::Duration::from_secs(5))
        .unwrap();
    let before = allocs();
    for i in 0..500 {
        let u = (i % 100) as f32 / 100.0;
        m.set_wheels(u, -u).unwrap();
        if i % 50 == 0 {
            m.heartbeat().unwrap();
        }
        m.poll().unwrap();
    }
    m.release().unwrap();
    let n = allocs() - before;
    let (_, ok) = sim.wait_for(std::time::Duration::from_secs(5), |s| s.stops >= 1);
    assert!(ok);
    assert!(m.stats().received > 0);
    assert_eq!(n, 0, "serial driver allocated {n} times in 500 ticks");
}

#[test]
fn gamepad_polls_do_not_allocate() {
    use dcoach_hw::gamepad::{Gamepad, GamepadConfig};
    use dcoach_hw::joystick::JsEvent;
    use dcoach_hw::{CorrectionInput, TeacherSignals};
    use std::io::Write;
    let p = std::env::temp_dir().join(format!("dcoach-js-alloc-{}", std::process::id()));
    let _ = std::fs::remove_file(&p);
    nix::unistd::mkfifo(&p, nix::sys::stat::Mode::from_bits_truncate(0o600)).unwrap();
    let mut w = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&p)
        .unwrap();
    let mut g = Gamepad::open(GamepadConfig {
        device: p.to_str().unwrap().into(),
        ..Default::default()
    })
    .unwrap();
    let mut ev = [0u8; 16];
    ev[..8].copy_from_slice(&JsEvent::axis(1, -30000).to_bytes());
    ev[8..].copy_from_slice(&JsEvent::axis(1, 0).to_bytes());
    let mut s = TeacherSignals::NONE;
    let before = allocs();
    let mut held = 0;
    for _ in 0..500 {
        w.write_all(&ev[..8]).unwrap();
        g.poll(&[], &mut s).unwrap();
        held += (s.held != 0) as u32;
        w.write_all(&ev[8..]).unwrap();
        g.poll(&[], &mut s).unwrap();
    }
    let n = allocs() - before;
    assert_eq!(held, 500);
    assert_eq!(n, 0, "gamepad allocated {n} times in 1000 polls");
    // More events than one poll reads (the bounded read, leftovers at the
    // next poll): no allocation either.
    let burst: Vec<u8> = (0..100)
        .flat_map(|i| JsEvent::axis(1, if i % 2 == 0 { -30000 } else { 0 }).to_bytes())
        .collect();
    let before = allocs();
    for _ in 0..200 {
        w.write_all(&burst).unwrap();
        g.poll(&[], &mut s).unwrap();
        g.poll(&[], &mut s).unwrap();
    }
    let n = allocs() - before;
    assert_eq!(g.stats().full_polls, 200);
    assert_eq!(n, 0, "gamepad allocated {n} times in 400 bounded polls");
    let _ = std::fs::remove_file(&p);
}

#[test]
fn a_gamepad_that_is_not_a_joystick_allocates_only_once() {
    use dcoach_hw::gamepad::{Gamepad, GamepadConfig};
    use dcoach_hw::{CorrectionInput, TeacherSignals};
    let mut g = Gamepad::open(GamepadConfig {
        device: "/dev/zero".into(),
        ..Default::default()
    })
    .unwrap();
    let mut s = TeacherSignals::NONE;
    assert!(g.poll(&[], &mut s).is_err()); // builds the error's text
    let before = allocs();
    for _ in 0..100 {
        assert!(g.poll(&[], &mut s).is_err());
    }
    let n = allocs() - before;
    assert_eq!(n, 0, "a refused gamepad allocated {n} times in 100 polls");
}

#[test]
fn yuyv_and_grey_conversion_do_not_allocate() {
    use dcoach_hw::camera::{CaptureFormat, FrameConverter};
    let (w, h) = (640usize, 480usize);
    let yuyv = vec![100u8; w * h * 2];
    let grey = vec![50u8; w * h];
    let mut out = vec![0u8; 64 * 64];
    let mut cy =
        FrameConverter::new(CaptureFormat::Yuyv, w as u32, h as u32, 0, 64, 64, 0, "t").unwrap();
    let mut cg =
        FrameConverter::new(CaptureFormat::Grey, w as u32, h as u32, 0, 64, 64, 0, "t").unwrap();
    let before = allocs();
    for _ in 0..20 {
        cy.convert(&yuyv, &mut out).unwrap();
        cg.convert(&grey, &mut out).unwrap();
    }
    assert_eq!(allocs() - before, 0);
}

/// A 640x480 JPEG of a noisy gradient, as a camera sends it.
fn camera_jpeg(sampling: Option<jpeg_encoder::SamplingFactor>, restart: u16) -> Vec<u8> {
    let (w, h) = (640usize, 480usize);
    let ycc: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            let (x, y) = (i % w, i / w);
            let n = ((i as u32).wrapping_mul(2_654_435_761) >> 27) as usize;
            [
                (30 + x / 4 + y / 8 + n) as u8,
                (100 + x % 50) as u8,
                (140 + y % 40) as u8,
            ]
        })
        .collect();
    let mut jpeg = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut jpeg, 80);
    enc.set_restart_interval(restart);
    match sampling {
        Some(s) => {
            enc.set_sampling_factor(s);
            enc.encode(&ycc, w as u16, h as u16, jpeg_encoder::ColorType::Ycbcr)
                .unwrap();
        }
        None => {
            let y: Vec<u8> = ycc.chunks_exact(3).map(|p| p[0]).collect();
            enc.encode(&y, w as u16, h as u16, jpeg_encoder::ColorType::Luma)
                .unwrap();
        }
    }
    jpeg
}

#[test]
fn mjpeg_conversion_does_not_allocate() {
    use dcoach_hw::camera::{CaptureFormat, FrameConverter};
    use jpeg_encoder::SamplingFactor as S;
    let with_dht = [
        camera_jpeg(Some(S::R_4_2_2), 0),
        camera_jpeg(Some(S::R_4_2_0), 0),
        camera_jpeg(Some(S::R_4_4_4), 0),
        camera_jpeg(None, 0),
        camera_jpeg(Some(S::R_4_2_2), 8),
    ];
    let frames: Vec<Vec<u8>> = with_dht
        .iter()
        .flat_map(|j| [j.clone(), strip_dht(j)])
        .collect();
    let truncated = frames[1][..frames[1].len() / 2].to_vec();
    let mut out = vec![0u8; 64 * 64];
    let mut cm = FrameConverter::new(CaptureFormat::Mjpeg, 640, 480, 0, 64, 64, 0, "t").unwrap();
    cm.convert(&frames[0], &mut out).unwrap();
    let before = allocs();
    let mut sum = 0u64;
    for i in 0..100 {
        cm.convert(&frames[i % frames.len()], &mut out).unwrap();
        sum += out.iter().map(|&p| p as u64).sum::<u64>();
        // A corrupt frame is dropped without allocating too.
        if i % 10 == 0 {
            assert!(cm.convert(&truncated, &mut out).is_err());
        }
    }
    let n = allocs() - before;
    println!(
        "MJPEG (4:2:2, 4:2:0, 4:4:4, gray, restart; with and without DHT) + truncated: \
         {n} allocations in 110 640x480 frames"
    );
    assert_eq!(n, 0, "MJPEG conversion allocated {n} times in 110 frames");
    assert!(sum > 100 * 64 * 64 * 20, "frames decoded to something");
    assert_eq!(cm.jpeg_fallbacks(), 0);
    // The counter sees allocations: a progressive frame takes the zune-jpeg
    // fallback, which allocates (and is counted).
    let ycc = vec![128u8; 64 * 48 * 3];
    let mut prog = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut prog, 80);
    enc.set_progressive(true);
    enc.encode(&ycc, 64, 48, jpeg_encoder::ColorType::Ycbcr)
        .unwrap();
    let mut cp = FrameConverter::new(CaptureFormat::Mjpeg, 64, 48, 0, 8, 8, 0, "t").unwrap();
    let mut small = [0u8; 64];
    let before = allocs();
    cp.convert(&prog, &mut small).unwrap();
    let n = allocs() - before;
    println!("progressive frame via the zune-jpeg fallback: {n} allocations");
    assert!(n > 0);
    assert_eq!(cp.jpeg_fallbacks(), 1);
}

/// A fixed-memory I²C bus that counts the bytes written.
struct CountingBus(usize);
impl embedded_hal::i2c::ErrorType for CountingBus {
    type Error = core::convert::Infallible;
}
impl embedded_hal::i2c::I2c for CountingBus {
    fn transaction(
        &mut self,
        _a: u8,
        ops: &mut [embedded_hal::i2c::Operation<'_>],
    ) -> Result<(), Self::Error> {
        for op in ops {
            if let embedded_hal::i2c::Operation::Write(w) = op {
                self.0 += w.len();
            }
        }
        Ok(())
    }
}

#[test]
fn pca9685_ticks_do_not_allocate() {
    use dcoach_hw::pca9685::{NoPin, Pca9685Config, Pca9685Motors};
    use dcoach_hw::{Actuator, DuckieDrive, Kinematics};
    let m =
        Pca9685Motors::<_, NoPin>::new(CountingBus(0), None, &Pca9685Config::default()).unwrap();
    let mut d = DuckieDrive::new(m, Kinematics::DUCKIETOWN_DEFAULT);
    let before = allocs();
    for i in 0..1000 {
        let v = ((i % 40) as f32 - 20.0) / 20.0;
        d.command(&[v, -v]).unwrap();
    }
    d.stop().unwrap();
    assert_eq!(allocs() - before, 0);
    assert!(d.into_inner().destroy().0 > 1000);
}
