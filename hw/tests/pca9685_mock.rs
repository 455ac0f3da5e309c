//! Register writes of the stock Duckiebot motor driver, checked against
//! `embedded-hal-mock`'s I²C (and GPIO) mocks.
#![cfg(feature = "motors-pca9685")]

use dcoach_hw::pca9685::{HatVersion, LinuxPca9685Motors, NoPin, Pca9685Config, Pca9685Motors};
use dcoach_hw::{Error, ErrorKind, WheelMotors};
use embedded_hal_mock::eh1::digital::{Mock as PinMock, State, Transaction as PinT};
use embedded_hal_mock::eh1::i2c::{Mock as I2cMock, Transaction as T};

const ADDR: u8 = 0x60;

fn on_l(ch: u8) -> u8 {
    6 + 4 * ch
}
fn off_l(ch: u8) -> u8 {
    8 + 4 * ch
}
/// Channel fully off (the OFF register's full-off bit).
fn full_off(ch: u8) -> T {
    T::write(ADDR, vec![off_l(ch), 0x00, 0x10])
}
/// Channel fully on: ON full-on bit, then OFF cleared.
fn full_on(ch: u8) -> [T; 2] {
    [
        T::write(ADDR, vec![on_l(ch), 0x00, 0x10]),
        T::write(ADDR, vec![off_l(ch), 0x00, 0x00]),
    ]
}
/// PWM channel at an 8-bit duty (ON 0, OFF duty*16).
fn pwm(ch: u8, duty: u16) -> T {
    let off = duty * 16;
    T::write(ADDR, vec![on_l(ch), 0, 0, off as u8, (off >> 8) as u8])
}

fn init_writes() -> Vec<T> {
    vec![
        T::write(ADDR, vec![0xFE, 3]), // prescale 3 ≈ 1526 Hz (chip asleep at power-up)
        T::write(ADDR, vec![0x00, 0x01]), // MODE1: wake (ALLCALL kept)
        T::write(ADDR, vec![0x00, 0x21]), // MODE1: auto-increment for 2-byte writes
    ]
}

fn release_writes(right_channels: bool) -> Vec<T> {
    let mut v = vec![full_off(8), full_off(10), full_off(9), full_off(13)];
    if right_channels {
        v.extend([full_off(11), full_off(12)]);
    }
    v
}

#[test]
fn hat_v2_register_writes() {
    let mut exp = init_writes();
    exp.extend(release_writes(true));
    // set_wheels(0.5, 0.5): duty floor(0.5*195+60) = 157; forward: in2 off, in1 on.
    exp.push(pwm(8, 157));
    exp.push(full_off(9));
    exp.extend(full_on(10));
    exp.push(pwm(13, 157));
    exp.push(full_off(12));
    exp.extend(full_on(11));
    // same command again: nothing. Then left speed change only: PWM only.
    exp.push(pwm(8, 255));
    // left reverses: PWM, then in1 off, in2 on.
    exp.push(pwm(8, 99)); // floor(0.2*195+60) = 99
    exp.push(full_off(10));
    exp.extend(full_on(9));
    // right inside the dead-zone: released (PWM off, both direction channels off).
    exp.push(full_off(13));
    exp.push(full_off(11));
    exp.push(full_off(12));
    // release(): always written, even where already released.
    exp.extend(release_writes(true));

    let mut i2c = I2cMock::new(&exp);
    let cfg = Pca9685Config {
        hat: HatVersion::V2,
        ..Pca9685Config::default()
    };
    let mut m = Pca9685Motors::<_, NoPin>::new(i2c.clone(), None, &cfg).unwrap();
    m.set_wheels(0.5, 0.5).unwrap();
    m.set_wheels(0.5, 0.5).unwrap();
    m.set_wheels(1.0, 0.5).unwrap();
    m.set_wheels(-0.2, 0.5).unwrap();
    m.set_wheels(-0.2, 0.005).unwrap();
    m.release().unwrap();
    i2c.done();
}

#[test]
fn hat_v3_right_direction_on_gpio() {
    let mut exp = init_writes();
    exp.extend(release_writes(false));
    exp.push(pwm(8, 255));
    exp.push(full_off(10));
    exp.extend(full_on(9)); // left backward
    exp.push(pwm(13, 118)); // floor(0.3*195+60) = 118; direction via GPIO
    exp.extend(release_writes(false)); // release: right direction is GPIO
    let mut i2c = I2cMock::new(&exp);
    // in1, in2: low at release, then forward (in1 high, in2 low), then low.
    let mut in1 = PinMock::new(&[
        PinT::set(State::Low),
        PinT::set(State::High),
        PinT::set(State::Low),
    ]);
    let mut in2 = PinMock::new(&[
        PinT::set(State::Low),
        PinT::set(State::Low),
        PinT::set(State::Low),
    ]);
    let cfg = Pca9685Config {
        hat: HatVersion::V3,
        ..Pca9685Config::default()
    };
    let mut m = Pca9685Motors::new(i2c.clone(), Some((in1.clone(), in2.clone())), &cfg).unwrap();
    m.set_wheels(-1.0, 0.3).unwrap();
    m.release().unwrap();
    i2c.done();
    in1.done();
    in2.done();
}

#[test]
fn chip_not_answering_is_disconnected() {
    use embedded_hal::i2c::{ErrorKind as K, NoAcknowledgeSource};
    let exp = [
        T::write(ADDR, vec![0xFE, 3]).with_error(K::NoAcknowledge(NoAcknowledgeSource::Address))
    ];
    let mut i2c = I2cMock::new(&exp);
    let e =
        Pca9685Motors::<_, NoPin>::new(i2c.clone(), None, &Pca9685Config::default()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(
        e.to_string().contains("/dev/i2c-1") && e.to_string().contains("i2cdetect"),
        "{e}"
    );
    i2c.done();
}

#[test]
fn missing_i2c_bus_is_a_clear_error() {
    let cfg = Pca9685Config {
        i2c_device: "/dev/i2c-dcoach-none".into(),
        ..Pca9685Config::default()
    };
    let e = LinuxPca9685Motors::open(&cfg).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    assert!(e.to_string().contains("/dev/i2c-dcoach-none"), "{e}");
    println!("{e}");
}
