extern crate std;

use super::*;
use crate::quant::{q4_0, q8_0, DType};
use crate::tokenizer::{AxisBins, TrajectoryTokenizer};
use proptest::prelude::*;
use std::vec;
use std::vec::Vec;

fn tokenizer() -> TrajectoryTokenizer {
    TrajectoryTokenizer::new(
        AxisBins::new(-12.0, 12.0, 256).unwrap(),
        AxisBins::new(-2.0, 60.0, 256).unwrap(),
        40,
    )
    .unwrap()
}

/// A small valid container: a Q8_0 matrix, a Q4_0 matrix, an F32 vector, an F16 vector and
/// two parameters.
fn sample() -> Vec<u8> {
    let w: Vec<f32> = (0..64 * 64)
        .map(|i| ((i % 97) as f32 - 48.0) / 50.0)
        .collect();
    let mut q8 = vec![0u8; DType::Q8_0.bytes_for(64 * 64).unwrap()];
    q8_0::quantize_into(&w, &mut q8).unwrap();
    let mut q4 = vec![0u8; DType::Q4_0.bytes_for(32 * 64).unwrap()];
    q4_0::quantize_into(&w[..32 * 64], &mut q4).unwrap();
    let norm: Vec<u8> = (0..64)
        .flat_map(|i| (1.0f32 + i as f32 / 64.0).to_le_bytes())
        .collect();
    let half: Vec<u8> = (0..3)
        .flat_map(|i| crate::quant::f32_to_f16_bits(i as f32).to_le_bytes())
        .collect();
    let tensors = [
        TensorSpec {
            name: "layers.0.attn.wq",
            dtype: DType::Q8_0,
            shape: &[64, 64],
            data: &q8,
        },
        TensorSpec {
            name: "layers.0.mlp.up",
            dtype: DType::Q4_0,
            shape: &[32, 64],
            data: &q4,
        },
        TensorSpec {
            name: "norm.weight",
            dtype: DType::F32,
            shape: &[64],
            data: &norm,
        },
        TensorSpec {
            name: "bias",
            dtype: DType::F16,
            shape: &[3],
            data: &half,
        },
    ];
    let params = [
        ParamSpec {
            name: "d_model",
            value: ParamValue::U32(64),
        },
        ParamSpec {
            name: "rms_eps",
            value: ParamValue::F32(1e-5),
        },
    ];
    let n = encoded_len(&tensors, &params).unwrap();
    let mut out = vec![0u8; n + 7];
    assert_eq!(
        write_container(&mut out, &tensors, &params, &tokenizer()).unwrap(),
        n
    );
    out.truncate(n);
    out
}

fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len();
    if n >= HEADER_LEN + TRAILER_LEN {
        let crc = super::CRC32.checksum(&bytes[..n - 4]);
        bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
    }
}

#[test]
fn round_trip() {
    let bytes = sample();
    let c = Container::parse(&bytes).unwrap();
    assert_eq!(c.tensor_count(), 4);
    assert_eq!(c.tokenizer(), tokenizer());
    assert_eq!(c.param_u32("d_model").unwrap(), 64);
    assert_eq!(c.param_f32("rms_eps").unwrap(), 1e-5);
    assert!(c.param_u32("rms_eps").is_err(), "kind is checked");
    let wq = c.tensor("layers.0.attn.wq").unwrap();
    assert_eq!((wq.dtype, wq.shape()), (DType::Q8_0, &[64u32, 64][..]));
    let m = wq.as_matrix().unwrap();
    assert_eq!((m.rows(), m.cols()), (64, 64));
    let norm = c.tensor("norm.weight").unwrap().as_vector().unwrap();
    assert_eq!(norm.get(63), Some(1.0 + 63.0 / 64.0));
    assert_eq!(
        c.tensor("bias").unwrap().as_vector().unwrap().get(2),
        Some(2.0)
    );
    assert!(matches!(
        c.tensor("nope"),
        Err(ContainerError::MissingTensor(_))
    ));
    assert!(c.require(&["norm.weight", "missing.one"]).is_err());
    assert!(wq.as_vector().is_err());
    for t in c.tensors() {
        let start = t.data.as_ptr() as usize - bytes.as_ptr() as usize;
        assert_eq!(start % ALIGN, 0, "{} aligned", t.name);
    }
}

#[test]
fn every_structural_defect_has_its_error() {
    let good = sample();
    let parse = |b: &[u8]| Container::parse(b).map(|_| ());
    // Truncation anywhere.
    for cut in [0, 10, 67, good.len() / 2, good.len() - 1] {
        assert!(
            matches!(parse(&good[..cut]), Err(ContainerError::Truncated { .. })),
            "cut {cut}"
        );
    }
    let mut extra = good.clone();
    extra.push(0);
    assert!(matches!(
        parse(&extra),
        Err(ContainerError::TrailingBytes { .. })
    ));

    let mutated = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut b = good.clone();
        f(&mut b);
        fix_crc(&mut b);
        parse(&b)
    };
    let put32 =
        |b: &mut Vec<u8>, at: usize, v: u32| b[at..at + 4].copy_from_slice(&v.to_le_bytes());
    assert_eq!(mutated(&|b| b[0] = b'X'), Err(ContainerError::BadMagic));
    assert_eq!(
        mutated(&|b| b[4] = 2),
        Err(ContainerError::UnsupportedVersion(2))
    );
    assert_eq!(
        mutated(&|b| b[6] = 1),
        Err(ContainerError::ReservedNotZero { offset: 6 })
    );
    assert_eq!(
        mutated(&|b| put32(b, 12, 100_000)),
        Err(ContainerError::TooManyTensors(100_000))
    );
    assert_eq!(
        mutated(&|b| put32(b, 16, 1 << 30)),
        Err(ContainerError::TooManyParams(1 << 30))
    );
    assert!(matches!(
        mutated(&|b| put32(b, 20, 5000)),
        Err(ContainerError::BadLayout { .. })
    ));
    assert!(matches!(
        mutated(&|b| put32(b, 24, 33)),
        Err(ContainerError::MisalignedPayload(33))
    ));
    assert!(matches!(
        mutated(&|b| put32(b, 28, 1)),
        Err(ContainerError::BadLayout { .. })
    ));
    assert!(
        matches!(
            mutated(&|b| {
                b[40] = 1;
                b[41] = 0;
            }),
            Err(ContainerError::BadTokenizer(_))
        ),
        "x bins = 1"
    );
    assert!(matches!(
        mutated(&|b| b[60] = 1),
        Err(ContainerError::ReservedNotZero { offset: 56 })
    ));

    // Tensor record 0 starts at 64.
    let rec = HEADER_LEN;
    assert!(matches!(
        mutated(&|b| b[rec + 6] = 3),
        Err(ContainerError::UnknownDType { id: 3, .. })
    ));
    assert!(
        matches!(
            mutated(&|b| b[rec + 7] = 0),
            Err(ContainerError::BadShape(_))
        ),
        "rank 0"
    );
    assert!(
        matches!(
            mutated(&|b| b[rec + 7] = 5),
            Err(ContainerError::BadShape(_))
        ),
        "rank 5"
    );
    assert!(
        matches!(
            mutated(&|b| put32(b, rec + 16, 9)),
            Err(ContainerError::BadShape(_))
        ),
        "unused dim"
    );
    assert!(
        matches!(
            mutated(&|b| put32(b, rec + 8, 0)),
            Err(ContainerError::BadShape(_))
        ),
        "zero dim"
    );
    assert!(matches!(
        mutated(&|b| put32(b, rec + 12, 48)),
        Err(ContainerError::NotBlockAligned(_))
    ));
    assert!(matches!(
        mutated(&|b| put32(b, rec + 8, 65)),
        Err(ContainerError::SizeMismatch { .. })
    ));
    assert!(matches!(
        mutated(&|b| {
            put32(b, rec + 8, 0x8000_0000);
            put32(b, rec + 12, 0x8000_0000);
        }),
        Err(ContainerError::BadShape(_) | ContainerError::SizeMismatch { .. })
    ));
    assert!(matches!(
        mutated(&|b| put32(b, rec + 24, 4)),
        Err(ContainerError::MisalignedTensor(_))
    ));
    assert!(matches!(
        mutated(&|b| put32(b, rec + 24, 1 << 20)),
        Err(ContainerError::TensorOutOfBounds(_))
    ));
    assert!(matches!(
        mutated(&|b| put32(b, rec, 1 << 20)),
        Err(ContainerError::BadName { index: 0, .. })
    ));
    assert!(matches!(
        mutated(&|b| b[rec + 4] = 0),
        Err(ContainerError::BadName { .. })
    ));
    // Second tensor pointing into the first one's data.
    assert!(matches!(
        mutated(&|b| put32(b, rec + TENSOR_RECORD_LEN + 24, 0)),
        Err(ContainerError::OverlappingTensors(_))
    ));
    // Second tensor renamed like the first (same name bytes).
    assert!(matches!(
        mutated(&|b| {
            let r2 = rec + TENSOR_RECORD_LEN;
            let (o, l) = (b[rec..rec + 4].to_vec(), b[rec + 4..rec + 6].to_vec());
            b[r2..r2 + 4].copy_from_slice(&o);
            b[r2 + 4..r2 + 6].copy_from_slice(&l);
        }),
        Err(ContainerError::DuplicateName(_))
    ));
    // Parameter records follow the 4 tensor records.
    let prec = HEADER_LEN + 4 * TENSOR_RECORD_LEN;
    assert!(matches!(
        mutated(&|b| b[prec + 6] = 2),
        Err(ContainerError::BadParam(_))
    ));
    assert!(matches!(
        mutated(&|b| {
            let p2 = prec + PARAM_RECORD_LEN;
            b[p2 + 8..p2 + 12].copy_from_slice(&f32::NAN.to_bits().to_le_bytes());
        }),
        Err(ContainerError::BadParam(_))
    ));

    // Any change without fixing the CRC.
    let mut b = good.clone();
    let last_payload = b.len() - 5;
    b[last_payload] ^= 0x40;
    assert!(matches!(parse(&b), Err(ContainerError::CrcMismatch { .. })));
}

#[test]
fn writer_refuses_invalid_specs() {
    let data = [0u8; 34];
    let t = |name, shape: &'static [u32], data: &'static [u8]| TensorSpec {
        name,
        dtype: DType::Q8_0,
        shape,
        data,
    };
    static D: [u8; 34] = [0; 34];
    let _ = data;
    for tensors in [
        vec![t("", &[1, 32], &D)],
        vec![t("a", &[1, 32], &D), t("a", &[1, 32], &D)],
        vec![t("a", &[1, 16], &D)],
        vec![t("a", &[2, 32], &D)],
        vec![t("a", &[], &D)],
    ] {
        assert!(matches!(
            encoded_len(&tensors, &[]),
            Err(ContainerError::InvalidSpec(_))
        ));
    }
    let ok = [t("a", &[1, 32], &D)];
    let mut small = [0u8; 16];
    assert!(matches!(
        write_container(&mut small, &ok, &[], &tokenizer()),
        Err(ContainerError::BufferTooSmall { .. })
    ));
}

#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Flip(usize, u8),
    Word(usize, u32),
    TensorField(usize, usize, u32),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0usize..20_000).prop_map(Mutation::Truncate),
        (0usize..20_000, 1u8..=255).prop_map(|(i, x)| Mutation::Flip(i, x)),
        (0usize..64, any::<u32>()).prop_map(|(i, v)| Mutation::Word(i, v)),
        (
            0usize..4,
            0usize..8,
            prop_oneof![
                Just(0u32),
                Just(1),
                Just(32),
                Just(64),
                Just(u32::MAX),
                any::<u32>()
            ]
        )
            .prop_map(|(t, f, v)| Mutation::TensorField(t, f, v)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Mutated containers (truncated, bytes flipped, header words and tensor offsets and
    /// shapes rewritten; CRC fixed up or not) parse to a typed error or a valid container,
    /// never a panic; a container that parses has every tensor inside the data.
    #[test]
    fn mutations_never_panic(muts in prop::collection::vec(mutation(), 1..4), fix in any::<bool>()) {
        let mut b = sample();
        for m in muts {
            match m {
                Mutation::Truncate(n) => b.truncate(n % (b.len() + 1)),
                Mutation::Flip(i, x) => { if !b.is_empty() { let i = i % b.len(); b[i] ^= x; } }
                Mutation::Word(i, v) => { let at = i / 4 * 4; if at + 4 <= b.len() { b[at..at + 4].copy_from_slice(&v.to_le_bytes()); } }
                Mutation::TensorField(t, f, v) => {
                    let at = HEADER_LEN + t * TENSOR_RECORD_LEN + f * 4;
                    if at + 4 <= b.len() { b[at..at + 4].copy_from_slice(&v.to_le_bytes()); }
                }
            }
        }
        if fix { fix_crc(&mut b); }
        if let Ok(c) = Container::parse(&b) {
            for t in c.tensors() {
                let start = t.data.as_ptr() as usize - b.as_ptr() as usize;
                prop_assert!(start + t.data.len() <= b.len());
                prop_assert_eq!(Some(t.data.len()), t.dtype.bytes_for(t.elements()));
                let _ = t.as_matrix();
                let _ = t.as_vector();
            }
        }
    }
}
