//! The core's integer forward pass against tract's run of the int8 ONNX
//! file: bit-exact on random weights and random observations (calibrated on
//! shifted, narrowed batches, so every entry has its own non-zero offset),
//! and on the shipped int8 files of format 2 (offsets 0); and the int8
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

/// Per entry a mean (most non-zero) and a spread, applied to a batch.
fn shift_strategy() -> impl Strategy<Value = Vec<(f32, f32)>> {
    proptest::collection::vec(
        (
            prop_oneof![1 => Just(0.0_f32), 4 => -1.5_f32..1.5],
            prop_oneof![Just(1.0_f32), 1e-3_f32..1.0],
        ),
        OBS_DIM,
    )
}

fn shifted(batch: &[[f32; OBS_DIM]], shift: &[(f32, f32)]) -> Vec<[f32; OBS_DIM]> {
    batch
        .iter()
        .map(|o| core::array::from_fn(|i| shift[i].0 + o[i] * shift[i].1))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn core_int8_equals_tract_int8_bit_for_bit(
        seed in any::<u64>(),
        raw in proptest::collection::vec(obs_strategy(), 8),
        shift in shift_strategy(),
    ) {
        let w = MlpWeights::random_policy(seed);
        // calibrated on shifted, narrowed observations: non-zero offsets, small steps
        let narrow = shifted(&raw, &shift);
        let q = onnx::quantize(&w, Some(&narrow[..4])).unwrap();
        prop_assert!(q.obs_offset.iter().filter(|&&o| o != 0.0).count() >= OBS_DIM / 2);
        // run on observations like the calibration's, and on the raw ones (mostly saturating)
        let batch: Vec<[f32; OBS_DIM]> = narrow.iter().chain(&raw).copied().collect();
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
    // a calibration batch with each entry's range off centre: non-zero offsets
    let calibration: Vec<[f32; OBS_DIM]> = onnx::default_calibration()
        .iter()
        .map(|o| core::array::from_fn(|i| 0.3 + 0.1 * i as f32 + 0.25 * o[i]))
        .collect();
    for q in [
        onnx::quantize(&w, None).unwrap(),
        onnx::quantize(&w, Some(&calibration)).unwrap(),
    ] {
        let file = onnx::load_bytes(&onnx::int8_onnx_bytes(&q, &ExportMeta::default()).unwrap(), "x.onnx").unwrap();
        let core = onnx::to_core(&q).unwrap();
        let mut obs = q.obs_offset.clone();
        obs[0] = 1e6;
        obs[1] = -1e6;
        obs[2] = f32::NAN;
        obs[3] += 0.5 / q.obs_inv_scale[3]; // about half a step of entry 3 off its centre
        obs[4] += 1.5 / q.obs_inv_scale[4]; // about one and a half of entry 4
        obs[5] = f32::INFINITY;
        obs[29] = 10.0; // an absent obstacle far above the cell
        let obs: [f32; OBS_DIM] = obs.try_into().unwrap();
        assert_eq!(
            file.run(&obs).unwrap().map(f32::to_bits),
            core.forward(&obs).map(f32::to_bits)
        );
    }
}

/// The shipped int8 files (format 2 until they are retrained: no `Sub`, no
/// `obs_offset`) still load, with offsets 0, and tract and the core agree
/// bit for bit on them.
#[test]
fn the_shipped_int8_files_of_format_2_load_and_match_the_core() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if !path.to_string_lossy().ends_with(".int8.onnx") {
            continue;
        }
        let file = onnx::load_file(&path).unwrap();
        let q = file.quantized().unwrap();
        let version = file
            .model
            .metadata_props
            .iter()
            .find(|p| p.key == "twinarm.format_version")
            .map(|p| p.value.clone());
        if version.as_deref() == Some("2") {
            assert_eq!(q.obs_offset, vec![0.0; OBS_DIM], "{}", path.display());
        }
        let core = onnx::to_core(&q).unwrap();
        let blob = Int8Policy::from_blob(&onnx::blob_from_onnx_file(&path).unwrap()).unwrap();
        assert_eq!(&blob, &*core);
        for obs in onnx::default_calibration().iter().step_by(97) {
            assert_eq!(
                file.run(obs).unwrap().map(f32::to_bits),
                core.forward(obs).map(f32::to_bits),
                "{}",
                path.display()
            );
        }
        seen += 1;
    }
    assert!(seen >= 6, "{seen} shipped int8 files");
}
