//! The core's integer forward pass against tract's run of the int8 ONNX
//! file: bit-exact on random weights and random observations; and the int8
//! logits close to the float ones.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use proptest::prelude::*;
use twinarm_host::onnx::{self, ExportMeta, MlpWeights};
use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::OBS_DIM;

fn obs_strategy() -> impl Strategy<Value = [f32; OBS_DIM]> {
    proptest::collection::vec(-2.0_f32..2.0, OBS_DIM).prop_map(|v| {
        let mut o = [0.0; OBS_DIM];
        o.copy_from_slice(&v);
        o
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn core_int8_equals_tract_int8_bit_for_bit(seed in any::<u64>(), batch in proptest::collection::vec(obs_strategy(), 8)) {
        let w = MlpWeights::random_policy(seed);
        let q = onnx::quantize(&w, Some(&batch[..4])).unwrap();
        let file = onnx::load_bytes(&onnx::int8_onnx_bytes(&q, &ExportMeta::default()).unwrap(), "random.int8.onnx").unwrap();
        let core = onnx::to_core(&q).unwrap();
        let blob = Int8Policy::from_blob(&onnx::blob_bytes(&q).unwrap()).unwrap();
        prop_assert_eq!(&blob, &*core);
        for obs in &batch {
            let tract = file.run(obs).unwrap();
            let ours = core.forward(obs);
            prop_assert_eq!(tract.map(f32::to_bits), ours.map(f32::to_bits), "obs {:?}", obs);
        }
    }

    #[test]
    fn float_round_trip_equals_the_reference_forward(seed in any::<u64>(), obs in obs_strategy()) {
        let w = MlpWeights::random_policy(seed);
        let file = onnx::load_bytes(&onnx::float_onnx_bytes(&w, &ExportMeta::default()).unwrap(), "random.onnx").unwrap();
        let tract = file.run(&obs).unwrap();
        let reference = w.forward(&obs);
        for (a, b) in tract.iter().zip(&reference) {
            prop_assert!((a - b).abs() <= 1e-5, "{a} vs {b}");
        }
    }
}

/// The int8 logits stay close to the float logits on the calibration's
/// distribution (measured: see the printed figure; random weights).
#[test]
fn int8_logits_are_close_to_float_logits() {
    let batch = onnx::default_calibration();
    let mut worst = 0.0_f32;
    let mut worst_rel = 0.0_f32;
    for seed in 0..2 {
        let w = MlpWeights::random_policy(seed);
        let core = onnx::to_core(&onnx::quantize(&w, None).unwrap()).unwrap();
        for obs in batch.iter().step_by(4) {
            let float = w.forward(obs);
            let int8 = core.forward(obs);
            let range = float.iter().fold(0.0_f32, |m, v| m.max(v.abs()));
            for (a, b) in float.iter().zip(&int8) {
                worst = worst.max((a - b).abs());
                worst_rel = worst_rel.max((a - b).abs() / range.max(1e-3));
            }
        }
    }
    println!("int8 vs float logits: max abs error {worst}, max error / max |logit| {worst_rel}");
    assert!(worst < 0.02, "{worst}");
}

#[test]
fn saturated_and_nan_observations_match_tract_too() {
    let w = MlpWeights::random_policy(77);
    let q = onnx::quantize(&w, None).unwrap();
    let file = onnx::load_bytes(&onnx::int8_onnx_bytes(&q, &ExportMeta::default()).unwrap(), "x.onnx").unwrap();
    let core = onnx::to_core(&q).unwrap();
    let mut obs = [0.0_f32; OBS_DIM];
    obs[0] = 1e6;
    obs[1] = -1e6;
    obs[2] = f32::NAN;
    obs[3] = 0.5 / q.obs_inv_scale[3]; // about half a step of entry 3
    obs[4] = 1.5 / q.obs_inv_scale[4]; // about one and a half of entry 4
    obs[29] = 10.0; // an absent obstacle far above the cell
    assert_eq!(
        file.run(&obs).unwrap().map(f32::to_bits),
        core.forward(&obs).map(f32::to_bits)
    );
}
