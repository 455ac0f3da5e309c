//! The model file: round trip, and clear refusals of damaged or foreign files.

use dcoach_agent::frame::FrameError;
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
    assert!(
        matches!(err, ModelError::Frame(FrameError::Truncated { .. })),
        "{err:?}"
    );
    assert!(err.to_string().contains("truncated"), "{err}");
    let err = read_model(&buf[..5], &cartpole::shape(), q.params_mut()).unwrap_err();
    assert!(matches!(
        err,
        ModelError::Frame(FrameError::Truncated { .. })
    ));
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
            matches!(err, ModelError::Frame(FrameError::Checksum { .. })),
            "byte {at}: {err:?}"
        );
        assert!(err.to_string().contains("damaged"), "{err}");
    }
    let mut bad = buf.clone();
    bad[0] = b'X';
    assert_eq!(
        read_model(&bad, &cartpole::shape(), q.params_mut()).unwrap_err(),
        ModelError::Frame(FrameError::BadMagic)
    );
    let mut bad = buf;
    bad[8] = 9;
    assert!(matches!(
        read_model(&bad, &cartpole::shape(), q.params_mut()).unwrap_err(),
        ModelError::Frame(FrameError::UnsupportedVersion { found: 9 })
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

/// A small bundle: a fake "encoder" (kind 2, 3 parameters) and the Cart-Pole
/// head, with `deployment`.
fn bundle(deployment: dcoach_agent::model::Deployment) -> (cartpole::Policy, Vec<u8>) {
    use dcoach_agent::model::{bundle_len, write_bundle};
    let (p, _) = policy_file();
    let es = Shape::new(ModelKind::Encoder, &[3]);
    let len = bundle_len(
        &es,
        3,
        &cartpole::shape(),
        cartpole::Policy::PARAMS,
        1,
        deployment,
    );
    let mut buf = vec![0u8; len];
    let n = write_bundle(
        &es,
        &[0.5, -1.0, 2.0],
        &cartpole::shape(),
        &[p.params()],
        deployment,
        &mut buf,
    )
    .unwrap();
    assert_eq!(n, len);
    (p, buf)
}

fn read(bytes: &[u8]) -> Result<(dcoach_agent::model::Deployment, cartpole::Policy), ModelError> {
    let es = Shape::new(ModelKind::Encoder, &[3]);
    let mut e = [0f32; 3];
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    let d = dcoach_agent::model::read_bundle(
        bytes,
        &es,
        &mut e,
        &cartpole::shape(),
        &mut [q.params_mut()],
    )?;
    assert_eq!(e, [0.5, -1.0, 2.0]);
    Ok((d, q))
}

#[test]
fn a_bundle_records_its_deployment_and_an_old_bundle_reads_as_the_network_alone() {
    use dcoach_agent::model::Deployment;
    let (p, alone) = bundle(Deployment::Alone);
    let (_, sym) = bundle(Deployment::Symmetric);
    // The record is a third file of 24 bytes; without it the bytes are the
    // bundle as written before the record existed.
    assert_eq!(sym.len(), alone.len() + 24);
    assert_eq!(&sym[..alone.len()], &alone[..]);
    assert_eq!(read(&alone).unwrap(), (Deployment::Alone, p));
    assert_eq!(read(&sym).unwrap(), (Deployment::Symmetric, p));
}

#[test]
fn a_damaged_or_unknown_deployment_record_is_refused() {
    use dcoach_agent::model::{write_model, Deployment};
    let (_, sym) = bundle(Deployment::Symmetric);
    let mut bad = sym.clone();
    let k = bad.len() - 12; // the record's code
    bad[k] ^= 1;
    assert!(matches!(
        read(&bad),
        Err(ModelError::Frame(FrameError::Checksum { .. }))
    ));
    // A record from a later build (code 7) is named, not ignored.
    let (_, alone) = bundle(Deployment::Alone);
    let mut later = alone.clone();
    let mut rec = [0u8; 24];
    write_model(&Shape::new(ModelKind::Deployment, &[7]), &[], &mut rec).unwrap();
    later.extend_from_slice(&rec);
    let e = read(&later).unwrap_err();
    assert_eq!(e, ModelError::UnknownDeployment { code: 7 });
    assert!(e.to_string().contains("code 7"), "{e}");
    // Bytes after the policy that are no record.
    let mut junk = alone.clone();
    junk.extend_from_slice(b"junk");
    assert!(read(&junk).is_err());
    // A truncated record.
    assert!(matches!(
        read(&sym[..sym.len() - 3]),
        Err(ModelError::Frame(FrameError::Truncated { .. }))
    ));
}

#[test]
fn a_bundle_of_several_heads_reads_back_whole_and_a_one_head_reader_refuses_it() {
    use dcoach_agent::model::{bundle_heads, bundle_len, read_bundle, write_bundle, Deployment};
    let (p, one) = bundle(Deployment::Symmetric);
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    q.init(&mut rand_pcg::Pcg64Mcg::seed_from_u64(10));
    let es = Shape::new(ModelKind::Encoder, &[3]);
    let ps = cartpole::shape();
    let len = bundle_len(
        &es,
        3,
        &ps,
        cartpole::Policy::PARAMS,
        2,
        Deployment::Symmetric,
    );
    let mut two = vec![0u8; len];
    let n = write_bundle(
        &es,
        &[0.5, -1.0, 2.0],
        &ps,
        &[p.params(), q.params()],
        Deployment::Symmetric,
        &mut two,
    )
    .unwrap();
    assert_eq!(n, len);
    // One policy file more than the one-head bundle, before the record.
    assert_eq!(two.len(), one.len() + ps.file_len(cartpole::Policy::PARAMS));
    assert_eq!(bundle_heads(&one).unwrap(), 1);
    assert_eq!(bundle_heads(&two).unwrap(), 2);
    let mut e = [0f32; 3];
    let (mut a, mut b): (cartpole::Policy, cartpole::Policy) =
        (bytemuck::Zeroable::zeroed(), bytemuck::Zeroable::zeroed());
    let d = read_bundle(
        &two,
        &es,
        &mut e,
        &ps,
        &mut [a.params_mut(), b.params_mut()],
    )
    .unwrap();
    assert_eq!((d, a, b), (Deployment::Symmetric, p, q));
    // A reader of one head is told how many the bundle holds.
    let err = read(&two).unwrap_err();
    assert_eq!(
        err,
        ModelError::HeadCount {
            found: 2,
            expected: 1
        }
    );
    assert!(err.to_string().contains("2 policy heads"), "{err}");
    // The second head damaged: refused by its checksum.
    let mut bad = two.clone();
    let k = one.len() - 24 + 40; // inside the second policy file
    bad[k] ^= 1;
    assert!(matches!(
        read_bundle(
            &bad,
            &es,
            &mut e,
            &ps,
            &mut [a.params_mut(), b.params_mut()]
        ),
        Err(ModelError::Frame(FrameError::Checksum { .. }))
    ));
    // No policy file at all after the encoder: an encoder alone, named so.
    let enc_only = &two[..es.file_len(3)];
    let e = read(enc_only).unwrap_err();
    assert!(matches!(e, ModelError::NotABundle { .. }), "{e:?}");
    assert!(e.to_string().contains("paths.encoder"), "{e}");
    // An encoder with its trained-for record is still an encoder alone.
    let mut recorded = enc_only.to_vec();
    let mut rec = [0u8; dcoach_agent::model::ENCODER_RECORD_LEN];
    write_model(
        &dcoach_agent::model::TrainedFor::Duckie.shape(),
        &[],
        &mut rec,
    )
    .unwrap();
    recorded.extend_from_slice(&rec);
    let e = read(&recorded).unwrap_err();
    assert!(matches!(e, ModelError::NotABundle { .. }), "{e:?}");
    assert!(matches!(
        dcoach_agent::model::first_head_shape(&recorded),
        Err(ModelError::NotABundle { .. })
    ));
    assert_eq!(
        dcoach_agent::model::first_head_shape(&two).unwrap(),
        cartpole::shape()
    );
    // A plain policy file where a bundle is read: named, not "truncated".
    let (_, plain) = policy_file();
    let e = read(&plain).unwrap_err();
    assert!(matches!(e, ModelError::NotABundle { .. }), "{e:?}");
    assert!(e.to_string().contains("policy 4-64-64-1"), "{e}");
    assert!(!e.to_string().contains("truncated"), "{e}");
}

#[test]
fn a_bundle_is_sized_by_its_bytes_not_by_what_its_headers_claim() {
    use dcoach_agent::model::{bundle_heads, MAX_BUNDLE_HEADS};
    let (_, one) = bundle(dcoach_agent::model::Deployment::Alone);
    let enc = &one[..Shape::new(ModelKind::Encoder, &[3]).file_len(3)];
    // Thousands of tiny, valid head files (a 1-wide "policy" of no
    // parameters) after the encoder: refused by count before anything is
    // sized by it.
    let tiny_shape = Shape::new(ModelKind::Policy, &[1]);
    let mut tiny = vec![0u8; tiny_shape.file_len(0)];
    write_model(&tiny_shape, &[], &mut tiny).unwrap();
    let mut many = enc.to_vec();
    for _ in 0..40_000 {
        many.extend_from_slice(&tiny);
    }
    assert!(many.len() < 1 << 20);
    let e = bundle_heads(&many).unwrap_err();
    assert_eq!(
        e,
        ModelError::TooManyHeads {
            max: MAX_BUNDLE_HEADS
        }
    );
    // A head header claiming 2^28 parameters in a file of a few hundred bytes.
    let mut claim = enc.to_vec();
    let mut head = tiny.clone();
    head[16..20].copy_from_slice(&(1u32 << 28).to_le_bytes());
    claim.extend_from_slice(&head);
    assert!(matches!(
        bundle_heads(&claim),
        Err(ModelError::Frame(FrameError::Truncated { .. }))
    ));
}

#[test]
fn a_sealed_file_of_nan_weights_is_refused_at_load() {
    let (mut p, _) = policy_file();
    p.params_mut()[17] = f32::NAN;
    p.params_mut()[40] = f32::INFINITY;
    let shape = cartpole::shape();
    let mut buf = vec![0u8; shape.file_len(cartpole::Policy::PARAMS)];
    write_model(&shape, p.params(), &mut buf).unwrap();
    let mut q: cartpole::Policy = bytemuck::Zeroable::zeroed();
    let e = read_model(&buf, &shape, q.params_mut()).unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::NotFinite {
                index: 17,
                count: 2,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("2 NaN or infinite weights"), "{e}");
    assert!(q.params().iter().all(|v| *v == 0.0), "nothing half-loaded");
}

#[test]
fn an_encoder_records_the_world_it_was_trained_for_and_another_world_refuses_it() {
    use dcoach_agent::model::TrainedFor;
    use dcoach_agent::rgb96_observer::{load_encoder, load_encoder_for};
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let car = models.join("encoder-car-racing.dcm");
    let duckie = models.join("encoder-duckie.dcm");
    // The shipped encoders say what they are.
    assert!(load_encoder_for(&car, TrainedFor::CarRacing).is_ok());
    assert!(load_encoder_for(&duckie, TrainedFor::Duckie).is_ok());
    // Same shape, other world: refused, both named.
    let e = load_encoder_for(&car, TrainedFor::Duckie).unwrap_err();
    assert!(
        e.contains("trained on Car Racing frames") && e.contains("needs one trained on Duckie"),
        "{e}"
    );
    let e = load_encoder_for(&duckie, TrainedFor::CarRacing).unwrap_err();
    assert!(e.contains("trained on Duckie camera frames"), "{e}");
    // An encoder file from before the record still loads (no world to check).
    let d = std::env::temp_dir().join(format!("dcoach-enc-old-{}.dcm", std::process::id()));
    let b = std::fs::read(&car).unwrap();
    std::fs::write(&d, &b[..b.len() - dcoach_agent::model::ENCODER_RECORD_LEN]).unwrap();
    let old = load_encoder_for(&d, TrainedFor::Duckie).unwrap();
    assert_eq!(old.params(), load_encoder(&car).unwrap().params());
    // A damaged record is refused, not ignored.
    let mut bad = b.clone();
    let k = bad.len() - 8;
    bad[k] ^= 1;
    std::fs::write(&d, &bad).unwrap();
    assert!(load_encoder_for(&d, TrainedFor::CarRacing).is_err());
    let _ = std::fs::remove_file(d);
}
