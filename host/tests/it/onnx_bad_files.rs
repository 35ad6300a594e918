//! Bad policy files are refused with an error naming the file and the
//! problem: empty, truncated, not ONNX, wrong opset, wrong shapes, missing
//! metadata, an int8 file without its observation steps or offsets or whose
//! graph does not centre the observation as its format says, a float file
//! where a blob is made; and the CLI's `policy run`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use prost::Message;
use twinarm_host::onnx::{self, ExportMeta, MlpWeights, PolicyKind};
use twinarm_shared::{ACT_DIM, OBS_DIM};

fn float_bytes() -> Vec<u8> {
    onnx::float_onnx_bytes(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap()
}

fn refused(bytes: &[u8]) -> String {
    onnx::load_bytes(bytes, "bad.onnx").unwrap_err().to_string()
}

#[test]
fn empty_file_is_refused() {
    let e = refused(&[]);
    assert!(e.starts_with("bad.onnx: empty file"), "{e}");
}

#[test]
fn not_onnx_is_refused() {
    let e = refused(b"this is not a protobuf, it is plain text\n");
    assert!(e.contains("bad.onnx") && e.contains("not an ONNX model"), "{e}");
}

#[test]
fn every_truncation_is_refused() {
    let b = float_bytes();
    for n in (1..b.len()).step_by(997).chain([b.len() - 1]) {
        let e = refused(&b[..n]);
        assert!(e.starts_with("bad.onnx: "), "{n}: {e}");
    }
}

#[test]
fn old_opset_is_refused() {
    let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    m.opset_import[0].version = 13;
    let e = refused(&m.encode_to_vec());
    assert!(e.contains("opset 13 is below the required 17"), "{e}");
}

#[test]
fn missing_metadata_is_refused() {
    let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    m.metadata_props.retain(|p| p.key != "twinarm.format_version");
    let e = refused(&m.encode_to_vec());
    assert!(e.contains("missing metadata `twinarm.format_version`"), "{e}");
}

#[test]
fn wrong_shapes_are_refused() {
    let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    let g = m.graph.as_mut().unwrap();
    g.input[0] = g.output[0].clone();
    g.input[0].name = "obs".to_string();
    let e = refused(&m.encode_to_vec());
    assert!(
        e.contains(&format!("has shape [1, {ACT_DIM}], expected [1, {OBS_DIM}]")),
        "{e}"
    );

    let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    m.graph.as_mut().unwrap().output[0].name = "actions".to_string();
    let e = refused(&m.encode_to_vec());
    assert!(e.contains("output is named `actions`, expected `logits`"), "{e}");
}

#[test]
fn an_int8_file_of_format_1_is_refused_and_a_float_one_still_loads() {
    let w = MlpWeights::random_policy(5);
    let set_version = |m: &mut tract_onnx::pb::ModelProto| {
        for p in &mut m.metadata_props {
            if p.key == "twinarm.format_version" {
                p.value = "1".to_string();
            }
        }
    };
    let mut m = onnx::int8_onnx_model(&onnx::quantize(&w, None).unwrap(), &ExportMeta::default()).unwrap();
    set_version(&mut m);
    let e = refused(&m.encode_to_vec());
    assert!(
        e.starts_with("bad.onnx: an int8 file of format version 1 (one input scale"),
        "{e}"
    );
    let mut m = onnx::float_onnx_model(&w, &ExportMeta::default()).unwrap();
    set_version(&mut m);
    assert_eq!(
        onnx::load_bytes(&m.encode_to_vec(), "old.onnx").unwrap().kind,
        PolicyKind::Float
    );
}

#[test]
fn an_int8_file_without_its_observation_steps_is_refused() {
    let mut m = onnx::int8_onnx_model(
        &onnx::quantize(&MlpWeights::random_policy(5), None).unwrap(),
        &ExportMeta::default(),
    )
    .unwrap();
    m.graph
        .as_mut()
        .unwrap()
        .initializer
        .retain(|t| t.name != onnx::OBS_INV_SCALE);
    let e = refused(&m.encode_to_vec());
    assert!(e.contains("missing initializer `obs_inv_scale`"), "{e}");
}

fn int8_model() -> (onnx::QuantizedMlp, tract_onnx::pb::ModelProto) {
    let w = MlpWeights::random_policy(5);
    let calibration: Vec<[f32; OBS_DIM]> = onnx::default_calibration()
        .iter()
        .map(|o| core::array::from_fn(|i| 0.2 + 0.5 * o[i]))
        .collect();
    let q = onnx::quantize(&w, Some(&calibration)).unwrap();
    let m = onnx::int8_onnx_model(&q, &ExportMeta::default()).unwrap();
    (q, m)
}

fn set_format(m: &mut tract_onnx::pb::ModelProto, version: &str) {
    for p in &mut m.metadata_props {
        if p.key == "twinarm.format_version" {
            p.value = version.to_string();
        }
    }
}

/// `m` as the int8 writer of format 2 made it: no `obs_offset`, no `Sub`,
/// the `Mul` by `obs_inv_scale` reading `obs`.
fn as_format_2(m: &mut tract_onnx::pb::ModelProto) {
    set_format(m, "2");
    let g = m.graph.as_mut().unwrap();
    g.initializer.retain(|t| t.name != onnx::OBS_OFFSET);
    g.node.retain(|n| n.op_type != "Sub");
    for n in &mut g.node {
        if n.op_type == "Mul" && n.input[1] == onnx::OBS_INV_SCALE {
            n.input[0] = "obs".to_string();
        }
    }
}

#[test]
fn an_int8_file_of_format_3_without_its_observation_offsets_is_refused() {
    let (_, mut m) = int8_model();
    m.graph
        .as_mut()
        .unwrap()
        .initializer
        .retain(|t| t.name != onnx::OBS_OFFSET);
    let e = refused(&m.encode_to_vec());
    assert_eq!(e, "bad.onnx: missing initializer `obs_offset`");
}

#[test]
fn an_int8_file_of_format_3_without_its_sub_node_is_refused() {
    // the offsets there, but the graph does not subtract them (the core would)
    let (_, mut m) = int8_model();
    let g = m.graph.as_mut().unwrap();
    g.node.retain(|n| n.op_type != "Sub");
    for n in &mut g.node {
        if n.op_type == "Mul" && n.input[1] == onnx::OBS_INV_SCALE {
            n.input[0] = "obs".to_string();
        }
    }
    let e = refused(&m.encode_to_vec());
    assert_eq!(
        e,
        "bad.onnx: `obs` is read by `Mul(obs, obs_inv_scale)`, expected `Sub(obs, obs_offset)` (format 3)"
    );
    // a Sub of the wrong operands, or one the Mul does not read, too
    let (_, mut m) = int8_model();
    let g = m.graph.as_mut().unwrap();
    for n in &mut g.node {
        if n.op_type == "Sub" {
            n.input.swap(0, 1);
        }
    }
    let e = refused(&m.encode_to_vec());
    assert!(e.contains("expected `Sub(obs, obs_offset)`"), "{e}");
    let (_, mut m) = int8_model();
    let g = m.graph.as_mut().unwrap();
    for n in &mut g.node {
        if n.op_type == "Mul" && n.input[1] == onnx::OBS_INV_SCALE {
            n.input[0] = "obs".to_string();
        }
    }
    let e = refused(&m.encode_to_vec());
    assert!(
        e.contains("`obs` is read by 2 nodes, expected one, `Sub(obs, obs_offset)`"),
        "{e}"
    );
}

#[test]
fn an_int8_file_of_format_2_loads_with_offsets_0_and_one_with_a_sub_node_is_refused() {
    let (q, mut m) = int8_model();
    assert!(q.obs_offset.iter().any(|&o| o != 0.0));
    as_format_2(&mut m);
    let file = onnx::load_bytes(&m.encode_to_vec(), "old.int8.onnx").unwrap();
    let old = file.quantized().unwrap();
    assert_eq!(old.obs_offset, vec![0.0; OBS_DIM]);
    assert_eq!((&old.obs_inv_scale, &old.layers), (&q.obs_inv_scale, &q.layers));
    // the graph it describes is the old one: tract and the core agree on it
    let core = onnx::to_core(&old).unwrap();
    let obs: [f32; OBS_DIM] = core::array::from_fn(|i| 0.2 + (i as f32 * 0.37).sin() * 0.4);
    assert_eq!(
        file.run(&obs).unwrap().map(f32::to_bits),
        core.forward(&obs).map(f32::to_bits)
    );
    // a format-3 graph labelled format 2: its Sub would go unseen by the core
    let (_, mut m) = int8_model();
    set_format(&mut m, "2");
    let e = refused(&m.encode_to_vec());
    assert_eq!(
        e,
        "bad.onnx: `obs` is read by `Sub(obs, obs_offset)`, expected `Mul(obs, obs_inv_scale)` (format 2)"
    );
}

#[test]
fn float_files_of_formats_1_2_and_3_load() {
    assert_eq!(onnx::FORMAT_VERSION, "3");
    for version in ["1", "2", "3"] {
        let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
        set_format(&mut m, version);
        assert_eq!(
            onnx::load_bytes(&m.encode_to_vec(), "f.onnx").unwrap().kind,
            PolicyKind::Float,
            "{version}"
        );
    }
    let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    set_format(&mut m, "4");
    let e = refused(&m.encode_to_vec());
    assert_eq!(e, "bad.onnx: format version 4 is not supported (expected 3)");
}

#[test]
fn inconsistent_weights_are_refused_before_tract() {
    let mut m = onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap();
    // the first weight matrix claims [OBS_DIM + 1, HIDDEN]
    m.graph.as_mut().unwrap().initializer[0].dims[0] += 1;
    let e = refused(&m.encode_to_vec());
    assert!(
        e.starts_with("bad.onnx: initializer `") && e.contains("its dims"),
        "{e}"
    );
}

#[test]
fn kinds_are_read_from_the_metadata() {
    let w = MlpWeights::random_policy(5);
    let meta = ExportMeta {
        curriculum: Some("grab".to_string()),
        doc: None,
    };
    let f = onnx::load_bytes(&onnx::float_onnx_bytes(&w, &meta).unwrap(), "f.onnx").unwrap();
    assert_eq!((f.kind, f.curriculum.as_deref()), (PolicyKind::Float, Some("grab")));
    let q = onnx::quantize(&w, None).unwrap();
    let i = onnx::load_bytes(&onnx::int8_onnx_bytes(&q, &meta).unwrap(), "i.onnx").unwrap();
    assert_eq!(i.kind, PolicyKind::Int8);
    assert_eq!(i.quantized().unwrap(), q);
}

#[test]
fn policy_run_prints_outputs_for_float_int8_and_blob_files() {
    let dir = std::env::temp_dir().join(format!("twinarm-onnx-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let w = MlpWeights::random_policy(9);
    let q = onnx::quantize(&w, None).unwrap();
    let float = dir.join("p.onnx");
    let int8 = dir.join("p.int8.onnx");
    let blob = dir.join("p.blob");
    onnx::write_float_onnx(&float, &w, &ExportMeta::default()).unwrap();
    onnx::write_int8_onnx(&int8, &q, &ExportMeta::default()).unwrap();
    std::fs::write(&blob, onnx::blob_from_onnx_file(&int8).unwrap()).unwrap();
    let obs: Vec<String> = (0..OBS_DIM)
        .map(|i| format!("{}", (i as f32 * 0.37).sin() * 0.8))
        .collect();
    let obs_arr: [f32; OBS_DIM] = core::array::from_fn(|i| obs[i].parse().unwrap());
    let run = |file: &std::path::Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_twinarm"))
            .args(["policy", "run", "--policy"])
            .arg(file)
            .args(["--obs", &obs.join(",")])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let outputs: Vec<f32> = v["outputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect();
        outputs
    };
    let reference = w.forward(&obs_arr);
    for (a, b) in run(&float).iter().zip(&reference) {
        assert!((a - b).abs() < 1e-5);
    }
    let core = onnx::to_core(&q).unwrap().forward(&obs_arr).to_vec();
    assert_eq!(run(&int8), core);
    assert_eq!(run(&blob), core);

    // a truncated file: exit 2 and the file named on stderr
    let bytes = std::fs::read(&float).unwrap();
    let cut = dir.join("cut.onnx");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_twinarm"))
        .args(["policy", "run", "--policy"])
        .arg(&cut)
        .args(["--obs", &obs.join(",")])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cut.onnx"));
    assert!(
        onnx::blob_from_onnx_file(&float)
            .unwrap_err()
            .to_string()
            .contains("float policy")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn float_model() -> tract_onnx::pb::ModelProto {
    onnx::float_onnx_model(&MlpWeights::random_policy(5), &ExportMeta::default()).unwrap()
}

#[test]
fn a_string_initializer_with_raw_data_is_refused_before_tract_sees_it() {
    use tract_onnx::pb::{TensorProto, tensor_proto::DataType};
    let mut m = float_model();
    m.graph.as_mut().unwrap().initializer.push(TensorProto {
        name: "extra".to_string(),
        data_type: DataType::String as i32,
        dims: vec![3],
        raw_data: vec![1, 2, 3],
        ..TensorProto::default()
    });
    let e = refused(&m.encode_to_vec());
    assert!(
        e.starts_with("bad.onnx: ") && e.contains("initializer `extra` has element type"),
        "{e}"
    );
}

#[test]
fn a_graph_with_no_nodes_is_refused() {
    let mut m = float_model();
    m.graph.as_mut().unwrap().node.clear();
    let e = refused(&m.encode_to_vec());
    assert_eq!(e, "bad.onnx: the graph has no nodes");
}

#[test]
fn nan_or_infinite_weights_are_refused() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut m = float_model();
        let t = m
            .graph
            .as_mut()
            .unwrap()
            .initializer
            .iter_mut()
            .find(|t| t.name == "l1.weight")
            .unwrap();
        if t.raw_data.is_empty() {
            t.float_data[3] = bad;
        } else {
            t.raw_data[12..16].copy_from_slice(&bad.to_le_bytes());
        }
        let e = refused(&m.encode_to_vec());
        assert_eq!(
            e, "bad.onnx: initializer `l1.weight` holds a NaN or infinite value",
            "{bad}"
        );
    }
}

#[test]
fn raw_data_shorter_than_its_dims_is_refused() {
    let mut m = float_model();
    let t = &mut m.graph.as_mut().unwrap().initializer[0];
    if t.raw_data.is_empty() {
        t.float_data.pop();
    } else {
        t.raw_data.truncate(t.raw_data.len() - 4);
    }
    let e = refused(&m.encode_to_vec());
    assert!(e.contains("values in") && e.contains("say"), "{e}");
}

/// `m` with every weight 1e38 (a flipped exponent bit): finite, so the
/// import takes it, but the first layer overflows to infinity and the
/// second's mixed signs make NaN of it.
fn overflowing(mut m: tract_onnx::pb::ModelProto) -> tract_onnx::pb::ModelProto {
    for t in &mut m.graph.as_mut().unwrap().initializer {
        if !t.name.ends_with(".weight") {
            continue;
        }
        let first = t.name == "l0.weight";
        let value = |i: usize| if first || i.is_multiple_of(2) { 1e38_f32 } else { -1e38 };
        if t.raw_data.is_empty() {
            for (i, v) in t.float_data.iter_mut().enumerate() {
                *v = value(i);
            }
        } else {
            for (i, c) in t.raw_data.chunks_exact_mut(4).enumerate() {
                c.copy_from_slice(&value(i).to_le_bytes());
            }
        }
    }
    m
}

#[test]
fn a_float_file_whose_finite_weights_give_nan_outputs_is_refused_naming_the_output_and_the_weight() {
    let policy = onnx::load_bytes(&overflowing(float_model()).encode_to_vec(), "flipped.onnx").unwrap();
    let e = policy.run(&[0.5; OBS_DIM]).unwrap_err().to_string();
    assert!(e.starts_with("flipped.onnx: output `logits` is not finite"), "{e}");
    assert!(e.contains("initializer `l"), "{e}");
    // and from the command line: exit 2, no outputs
    let dir = std::env::temp_dir().join(format!("twinarm_onnx_nan_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("flipped.onnx");
    std::fs::write(&path, overflowing(float_model()).encode_to_vec()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_twinarm"))
        .args(["policy", "run", "--policy"])
        .arg(&path)
        .args(["--obs", &vec!["0.5"; OBS_DIM].join(",")])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(
        stderr.contains("flipped.onnx: output `logits` is not finite"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
