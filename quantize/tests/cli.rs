//! `drivelm-quantize` end to end: safetensors in, GGUF and device containers out.

use candle_core::quantized::gguf_file;
use drivelm_core::container::Container;
use drivelm_core::quant::{q4_0, q8_0, DType};
use safetensors::tensor::{Dtype, TensorView};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tool(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_drivelm-quantize"))
        .args(args)
        .output()
        .unwrap()
}

fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n as u32)
        .map(|i| {
            let h = (i.wrapping_mul(2_654_435_761) ^ seed).wrapping_mul(40_503);
            (h % 2001) as f32 / 1000.0 - 1.0
        })
        .collect()
}

struct Model {
    _dir: tempfile::TempDir,
    path: PathBuf,
    tensors: Vec<(&'static str, Vec<usize>, Vec<f32>)>,
}

/// A safetensors file with f32, f16 and bf16 tensors, matrices and vectors, and DriveLM
/// metadata.
fn model(with_metadata: bool) -> Model {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.safetensors");
    let tensors: Vec<(&'static str, Vec<usize>, Vec<f32>)> = vec![
        ("layers.0.attn.wq", vec![64, 128], values(64 * 128, 1)),
        ("layers.0.mlp.up", vec![128, 64], values(128 * 64, 2)),
        ("tok_embeddings", vec![40, 64], values(40 * 64, 3)),
        ("norm.weight", vec![64], values(64, 4)),
        ("odd.proj", vec![8, 48], values(8 * 48, 5)),
    ];
    let encoded: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .enumerate()
        .map(|(i, (n, s, v))| {
            let (dt, bytes): (Dtype, Vec<u8>) = match i {
                2 => (
                    Dtype::F16,
                    v.iter()
                        .flat_map(|x| half::f16::from_f32(*x).to_le_bytes())
                        .collect(),
                ),
                4 => (
                    Dtype::BF16,
                    v.iter()
                        .flat_map(|x| half::bf16::from_f32(*x).to_le_bytes())
                        .collect(),
                ),
                _ => (Dtype::F32, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
            };
            (n.to_string(), dt, s.clone(), bytes)
        })
        .collect();
    let views: Vec<(String, TensorView<'_>)> = encoded
        .iter()
        .map(|(n, dt, s, b)| (n.clone(), TensorView::new(*dt, s.clone(), b).unwrap()))
        .collect();
    let mut meta = HashMap::new();
    if with_metadata {
        meta.insert(
            "drivelm.tokenizer".to_string(),
            r#"{"x":{"min":-12.0,"max":12.0,"bins":256},"y":{"min":-2.0,"max":60.0,"bins":256},"offset":40}"#.to_string(),
        );
        meta.insert(
            "drivelm.params".to_string(),
            r#"{"d_model": 64, "rms_eps": 1e-5}"#.to_string(),
        );
    }
    safetensors::serialize_to_file(views, Some(meta), &path).unwrap();
    // Values as the file stores them (f16 / bf16 rounding included).
    let stored = tensors
        .into_iter()
        .enumerate()
        .map(|(i, (n, s, v))| {
            let v = match i {
                2 => v.iter().map(|x| half::f16::from_f32(*x).to_f32()).collect(),
                4 => v
                    .iter()
                    .map(|x| half::bf16::from_f32(*x).to_f32())
                    .collect(),
                _ => v,
            };
            (n, s, v)
        })
        .collect();
    Model {
        _dir: dir,
        path,
        tensors: stored,
    }
}

fn ours(values: &[f32], dtype: DType) -> Vec<u8> {
    let mut out = vec![0u8; dtype.bytes_for(values.len()).unwrap()];
    match dtype {
        DType::Q8_0 => q8_0::quantize_into(values, &mut out).unwrap(),
        DType::Q4_0 => q4_0::quantize_into(values, &mut out).unwrap(),
        DType::F16 => {
            for (o, v) in out.chunks_exact_mut(2).zip(values) {
                o.copy_from_slice(&half::f16::from_f32(*v).to_le_bytes());
            }
        }
        DType::F32 => {
            for (o, v) in out.chunks_exact_mut(4).zip(values) {
                o.copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

fn out_path(m: &Model, name: &str) -> PathBuf {
    m.path.parent().unwrap().join(name)
}

#[test]
fn gguf_output_loads_in_candle_with_identical_bytes() {
    let m = model(true);
    let out = out_path(&m, "model.gguf");
    let r = tool(&[
        m.path.as_os_str(),
        "--dtype".as_ref(),
        "q4_0".as_ref(),
        "--rule".as_ref(),
        "tok_*=f16".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let table = String::from_utf8(r.stdout).unwrap();
    assert!(table.contains("total: 5 tensors"), "{table}");

    let mut f = std::fs::File::open(&out).unwrap();
    let content = gguf_file::Content::read(&mut f).unwrap();
    let expect: [(&str, DType); 5] = [
        ("layers.0.attn.wq", DType::Q4_0),
        ("layers.0.mlp.up", DType::Q4_0),
        ("tok_embeddings", DType::F16),
        ("norm.weight", DType::F32),
        ("odd.proj", DType::F32),
    ];
    for ((name, shape, vals), (ename, dtype)) in m.tensors.iter().zip(expect) {
        assert_eq!(*name, ename);
        let q = content
            .tensor(&mut f, name, &candle_core::Device::Cpu)
            .unwrap();
        assert_eq!(q.shape().dims(), shape.as_slice(), "{name}");
        assert_eq!(
            drivelm_quantize::source::core_dtype(q.dtype()),
            Some(dtype),
            "{name}"
        );
        assert!(
            q.data().unwrap().as_ref() == ours(vals, dtype).as_slice(),
            "{name}: bytes differ"
        );
    }
    assert!(content.metadata["drivelm.tokenizer"]
        .to_string()
        .unwrap()
        .contains("\"bins\":256"));
    assert_eq!(
        content.metadata["drivelm.param.d_model"].to_u32().unwrap(),
        64
    );

    // GGUF in, GGUF out: unchanged types keep their bytes.
    let again = out_path(&m, "again.gguf");
    let r = tool(&[
        out.as_os_str(),
        "--dtype".as_ref(),
        "q4_0".as_ref(),
        "--rule".as_ref(),
        "tok_*=f16".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        again.as_os_str(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let mut g = std::fs::File::open(&again).unwrap();
    let c2 = gguf_file::Content::read(&mut g).unwrap();
    for (name, _, _) in &m.tensors {
        let a = content
            .tensor(&mut f, name, &candle_core::Device::Cpu)
            .unwrap();
        let b = c2.tensor(&mut g, name, &candle_core::Device::Cpu).unwrap();
        assert!(a.data().unwrap() == b.data().unwrap(), "{name}");
    }
}

/// Parses the tool's table into name -> (dtype, bytes, rmse, max_abs).
fn table_rows(table: &str) -> HashMap<String, (String, usize, f64, f64)> {
    table
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with("total") && !l.starts_with("wrote"))
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let n = f.len();
            (
                f[0].to_string(),
                (
                    f[2].to_string(),
                    f[n - 4].parse().unwrap(),
                    f[n - 3].parse().unwrap(),
                    f[n - 2].parse().unwrap(),
                ),
            )
        })
        .collect()
}

#[test]
fn container_round_trip_reports_the_error_it_has() {
    let m = model(true);
    let out = out_path(&m, "model.dlmc");
    let r = tool(&[
        m.path.as_os_str(),
        "--dtype".as_ref(),
        "q8_0".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let rows = table_rows(&String::from_utf8(r.stdout).unwrap());

    let bytes = std::fs::read(&out).unwrap();
    let c = Container::parse(&bytes).unwrap();
    assert_eq!(c.param_u32("d_model").unwrap(), 64);
    assert_eq!(c.tokenizer().layout().offset, 40);
    for (name, shape, vals) in &m.tensors {
        let t = c.tensor(name).unwrap();
        let dims: Vec<usize> = t.shape().iter().map(|d| *d as usize).collect();
        assert_eq!(&dims, shape);
        let mut back = vec![0.0f32; vals.len()];
        match t.as_matrix() {
            Ok(mat) => {
                for r in 0..mat.rows() {
                    mat.row(r)
                        .unwrap()
                        .to_f32(&mut back[r * mat.cols()..(r + 1) * mat.cols()])
                        .unwrap();
                }
            }
            Err(_) => t.as_vector().unwrap().to_f32(&mut back).unwrap(),
        }
        let mut se = 0.0f64;
        let mut max_abs = 0.0f64;
        for (a, b) in vals.iter().zip(&back) {
            let d = f64::from(*a) - f64::from(*b);
            se += d * d;
            max_abs = max_abs.max(d.abs());
        }
        let rmse = (se / vals.len() as f64).sqrt();
        let (dtype, nbytes, rep_rmse, rep_max) = &rows[*name];
        assert_eq!(dtype, t.dtype.name());
        assert_eq!(*nbytes, t.data.len());
        // The printed figures (4 significant digits) are the ones the container has.
        assert!(
            (rmse - rep_rmse).abs() <= 1e-3 * rmse.max(1e-12),
            "{name}: rmse {rmse} vs {rep_rmse}"
        );
        assert!(
            (max_abs - rep_max).abs() <= 1e-3 * max_abs.max(1e-12),
            "{name}: max {max_abs} vs {rep_max}"
        );
        // And they are what Q8_0 allows: half a step d = |x|max / 127, plus the f16 rounding
        // of d (relative 2^-11) times the largest quant 127.
        if t.dtype == DType::Q8_0 {
            let amax = vals.iter().fold(0.0f32, |a, v| a.max(v.abs())) as f64;
            assert!(
                max_abs <= amax / 127.0 * (0.5 + 127.0 / 2048.0),
                "{name}: {max_abs}"
            );
            assert!(rmse > 0.0);
        } else {
            assert_eq!(max_abs, 0.0, "{name} is stored exactly");
        }
    }
    let text = tool(&["inspect".as_ref(), out.as_os_str()]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("DriveLM-RS model container v1")
            && text.contains("layers.0.attn.wq")
            && text.contains("q8_0"),
        "{text}"
    );
}

fn stderr_of(args: &[&std::ffi::OsStr]) -> String {
    let r = tool(args);
    assert!(!r.status.success());
    String::from_utf8(r.stderr).unwrap()
}

#[test]
fn errors_name_file_tensor_and_field() {
    let m = model(false);
    let dlmc = out_path(&m, "x.dlmc");
    let e = stderr_of(&[m.path.as_os_str(), "-o".as_ref(), dlmc.as_os_str()]);
    assert!(
        e.contains("model.safetensors") && e.contains("--tokenizer"),
        "{e}"
    );
    assert!(!dlmc.exists(), "no partial output");

    let e = stderr_of(&[
        m.path.as_os_str(),
        "--dtype".as_ref(),
        "q5_1".as_ref(),
        "-o".as_ref(),
        dlmc.as_os_str(),
    ]);
    assert!(e.contains("q5_1"), "{e}");
    let e = stderr_of(&[
        m.path.as_os_str(),
        "--rule".as_ref(),
        "odd.*=q8_0".as_ref(),
        "-o".as_ref(),
        out_path(&m, "y.gguf").as_os_str(),
    ]);
    assert!(
        e.contains("odd.proj") && e.contains("multiple of 32"),
        "{e}"
    );
    let e = stderr_of(&[
        m.path.as_os_str(),
        "-o".as_ref(),
        out_path(&m, "y.bin").as_os_str(),
    ]);
    assert!(e.contains(".gguf") && e.contains(".dlmc"), "{e}");

    let junk = out_path(&m, "junk.safetensors");
    std::fs::write(&junk, b"\x10\x00\x00\x00\x00\x00\x00\x00{\"a\":").unwrap();
    let e = stderr_of(&[
        junk.as_os_str(),
        "-o".as_ref(),
        out_path(&m, "z.gguf").as_os_str(),
    ]);
    assert!(e.contains("junk.safetensors"), "{e}");

    // An integer tensor: named with its field.
    let ints = out_path(&m, "ints.safetensors");
    let data = vec![0u8; 16];
    let v = TensorView::new(Dtype::I32, vec![4], &data).unwrap();
    safetensors::serialize_to_file(vec![("counts".to_string(), v)], None, &ints).unwrap();
    let e = stderr_of(&[
        ints.as_os_str(),
        "-o".as_ref(),
        out_path(&m, "z.gguf").as_os_str(),
    ]);
    assert!(
        e.contains("ints.safetensors") && e.contains("`counts`") && e.contains("dtype"),
        "{e}"
    );

    let e = stderr_of(&["inspect".as_ref(), m.path.as_os_str()]);
    assert!(e.contains("neither a GGUF"), "{e}");
    let _ = Path::new("");
}
