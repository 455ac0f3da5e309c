//! Model files, encoders and pixel-policy bundles (`.dcm`).
#![no_main]
use dcoach_agent::encoder::EncoderWeights;
use dcoach_agent::model;
use dcoach_agent::preset::cartpole;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (reseal, mut b) = dcoach_fuzz::mode(data);
    if reseal {
        dcoach_fuzz::reseal_model(&mut b);
    }
    let _ = model::read_shape(&b);
    let mut p = vec![0f32; cartpole::Policy::PARAMS];
    if model::read_model(&b, &cartpole::shape(), &mut p).is_ok() {
        assert!(p.iter().all(|v| v.is_finite()));
    }
    let mut w: EncoderWeights = bytemuck_zeroed();
    let _ = model::read_encoder(&b, &EncoderWeights::shape(), w.params_mut());
    // A bundle as the loaders read it: heads counted (bounded) first.
    if let Ok(n) = model::bundle_heads(&b) {
        assert!(n <= model::MAX_BUNDLE_HEADS);
        let mut heads: Vec<Vec<f32>> = (0..n.max(1))
            .map(|_| vec![0f32; dcoach_agent::duckie::Policy::PARAMS])
            .collect();
        let mut slices: Vec<&mut [f32]> = heads.iter_mut().map(|h| &mut h[..]).collect();
        let _ = model::read_bundle(
            &b,
            &EncoderWeights::shape(),
            w.params_mut(),
            &dcoach_agent::duckie::shape(),
            &mut slices,
        );
    }
});

fn bytemuck_zeroed() -> EncoderWeights {
    // EncoderWeights is plain f32 arrays.
    unsafe { core::mem::zeroed() }
}
