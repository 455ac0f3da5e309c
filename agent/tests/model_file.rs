//! The model file: round trip, and clear refusals of damaged or foreign files.

use dcoach_agent::model::{read_model, read_shape, write_model, ModelError, ModelKind, Shape};
use dcoach_agent::nn::Mlp;
use dcoach_agent::preset::cartpole;
use rand::SeedableRng;

fn policy_file() -> (cartpole::Policy, Vec<u8>) {
    let mut p: cartpole::Policy = bytemuck::Zeroable::zeroed();
    p.init(&mut rand_pcg::Pcg64Mcg::seed_from_u64(9));
    let shape = cartpole::shape();
    let mut buf = vec![0u8; shape.file_len(cartpole::Policy::PARAMS)];
    let n = write_model(&shape, p.params(), &mut buf).unwrap();
    assert_eq!(n, buf.len());
    (p, buf)
}

#[test]
fn round_trip_is_exact() {
    let (p, buf) = policy_file();
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    read_model(&buf, &cartpole::shape(), q.params_mut()).unwrap();
    assert_eq!(p, q);
    assert_eq!(read_shape(&buf).unwrap().dims(), &[4, 64, 64, 1]);
}

#[test]
fn truncated_file_is_refused() {
    let (_, buf) = policy_file();
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    let err = read_model(&buf[..buf.len() - 7], &cartpole::shape(), q.params_mut()).unwrap_err();
    assert!(matches!(err, ModelError::Truncated { .. }), "{err:?}");
    assert!(err.to_string().contains("truncated"), "{err}");
    let err = read_model(&buf[..5], &cartpole::shape(), q.params_mut()).unwrap_err();
    assert!(matches!(err, ModelError::Truncated { .. }));
}

#[test]
fn flipped_byte_is_refused_as_damaged() {
    let (_, buf) = policy_file();
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    for at in [40usize, 1000, buf.len() / 2, buf.len() - 5] {
        let mut bad = buf.clone();
        bad[at] ^= 0x10;
        let err = read_model(&bad, &cartpole::shape(), q.params_mut()).unwrap_err();
        assert!(
            matches!(err, ModelError::Checksum { .. }),
            "byte {at}: {err:?}"
        );
        assert!(err.to_string().contains("damaged"), "{err}");
    }
    let mut bad = buf.clone();
    bad[0] = b'X';
    assert_eq!(
        read_model(&bad, &cartpole::shape(), q.params_mut()).unwrap_err(),
        ModelError::BadMagic
    );
    let mut bad = buf;
    bad[8] = 9;
    assert!(matches!(
        read_model(&bad, &cartpole::shape(), q.params_mut()).unwrap_err(),
        ModelError::UnsupportedVersion { found: 9 }
    ));
}

#[test]
fn file_of_another_shape_is_refused_naming_both_shapes() {
    let mut other: Mlp<4, 32, 32, 1> = bytemuck::Zeroable::zeroed();
    other.init(&mut rand_pcg::Pcg64Mcg::seed_from_u64(1));
    let shape = Shape::new(ModelKind::Policy, &Mlp::<4, 32, 32, 1>::SHAPE);
    let mut buf = vec![0u8; shape.file_len(Mlp::<4, 32, 32, 1>::PARAMS)];
    write_model(&shape, other.params(), &mut buf).unwrap();
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    let err = read_model(&buf, &cartpole::shape(), q.params_mut()).unwrap_err();
    assert!(matches!(err, ModelError::ShapeMismatch { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("policy 4-32-32-1") && msg.contains("policy 4-64-64-1"),
        "{msg}"
    );
}
