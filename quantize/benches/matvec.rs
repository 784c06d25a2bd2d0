//! Matrix-vector products, ours against candle-core's `QMatMul`, side by side in one run:
//! ns per product (activation quantization included on both sides), the ratio, and GMAC/s,
//! single-threaded. Run: `cargo bench -p drivelm-quantize --bench matvec`.
//!
//! Rounds alternate between the implementations and the median round is reported, so that
//! load on a shared machine affects all alike. candle chooses its kernel by CPU: on
//! AVX-512 VNNI / AVX-VNNI CPUs its Q8_0 path repacks the weights and quantizes activations
//! to 256-value blocks; elsewhere (and with `MISTRALRS_FORCE_AVX2=1`) it runs the
//! ggml-standard AVX2 path. One table per available x86 kernel (packed and row-major
//! layouts): AVX-512 VNNI against candle's defaults, AVX2 + FMA in a child process against
//! candle pinned to that standard path. `DRIVELM_KERNEL=avx2-fma` (or `avx512-vnni`)
//! measures one kernel only.

use candle_core::quantized::{GgmlDType, QMatMul, QTensor};
use candle_core::{Device, Module, Tensor};
use drivelm_core::quant::{DType, Kernel, MatrixView, PackedMatrix};
use std::hint::black_box;
use std::time::Instant;

const SHAPES: [(usize, usize); 3] = [(64, 256), (256, 64), (128, 512)];
const ROUNDS: usize = 101;
const CHILD: &str = "DRIVELM_BENCH_CHILD";

fn values(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// One of our implementations: a kernel over the ggml layout, or (`packed`) over the
/// layout repacked at load time.
#[derive(Clone, Copy)]
struct Ours {
    kernel: Kernel,
    packed: bool,
}

fn label(k: Ours) -> String {
    if k.packed {
        format!("packed {}", k.kernel.name())
    } else {
        k.kernel.name().to_string()
    }
}

fn run(k: Ours, m: &MatrixView, p: &PackedMatrix, x: &[f32], scratch: &mut [u8], out: &mut [f32]) {
    if k.packed {
        p.matvec_with(k.kernel, x, scratch, out).unwrap();
    } else {
        m.matvec_with(k.kernel, x, scratch, out).unwrap();
    }
}

/// One measured case: ns per call for each of our kernels (in `kernels` order) and candle.
fn measure(rows: usize, cols: usize, dtype: DType, kernels: &[Ours]) -> (Vec<f64>, f64) {
    let gdt = if dtype == DType::Q8_0 {
        GgmlDType::Q8_0
    } else {
        GgmlDType::Q4_0
    };
    let w = values(rows * cols, 7 + rows as u64);
    let x = values(cols, 99);
    let q = QTensor::quantize(
        &Tensor::from_vec(w, (rows, cols), &Device::Cpu).unwrap(),
        gdt,
    )
    .unwrap();
    let bytes = q.data().unwrap().into_owned();
    let mm = QMatMul::from_qtensor(q).unwrap();
    let xt = Tensor::from_vec(x.clone(), (1, cols), &Device::Cpu).unwrap();
    let m = MatrixView::new(dtype, rows, cols, &bytes).unwrap();
    let mut packed_buf = vec![0u8; m.packed_bytes()];
    let p = m.pack_into(&mut packed_buf).unwrap();
    let mut scratch = vec![0u8; m.scratch_bytes()];
    let mut out = vec![0.0f32; rows];
    let mut check = vec![0.0f32; rows];
    m.matvec_with(Kernel::Reference, &x, &mut scratch, &mut check)
        .unwrap();
    for _ in 0..300 {
        for k in kernels {
            run(*k, &m, &p, &x, &mut scratch, &mut out);
            assert_eq!(out, check, "{} differs from the reference", label(*k));
        }
        black_box(mm.forward(&xt).unwrap());
    }
    let t = Instant::now();
    for _ in 0..200 {
        black_box(mm.forward(&xt).unwrap());
    }
    let iters = ((1e-3 / (t.elapsed().as_secs_f64() / 200.0)) as usize).clamp(20, 20_000);
    let mut ours = vec![Vec::new(); kernels.len()];
    let mut theirs = Vec::new();
    for _ in 0..ROUNDS {
        for (k, samples) in kernels.iter().zip(ours.iter_mut()) {
            let t = Instant::now();
            for _ in 0..iters {
                run(*k, &m, &p, black_box(&x), &mut scratch, &mut out);
                black_box(&out);
            }
            samples.push(t.elapsed().as_nanos() as f64 / iters as f64);
        }
        let t = Instant::now();
        for _ in 0..iters {
            black_box(mm.forward(black_box(&xt)).unwrap());
        }
        theirs.push(t.elapsed().as_nanos() as f64 / iters as f64);
    }
    (ours.into_iter().map(median).collect(), median(theirs))
}

fn table(title: &str, kernels: &[Ours]) {
    println!("{title}");
    print!("{:<6} {:>8}", "dtype", "shape");
    for k in kernels {
        print!(" {:>13}", format!("{} ns", label(*k)));
    }
    println!(
        " {:>10} {:>8} {:>11} {:>13}",
        "candle ns", "speedup", "GMAC/s best", "GMAC/s candle"
    );
    for (rows, cols) in SHAPES {
        for dtype in [DType::Q8_0, DType::Q4_0] {
            let (ours, candle) = measure(rows, cols, dtype, kernels);
            let best = ours.iter().cloned().fold(f64::INFINITY, f64::min);
            let macs = (rows * cols) as f64;
            print!("{:<6} {:>8}", dtype.name(), format!("{rows}x{cols}"));
            for v in &ours {
                print!(" {v:>13.0}");
            }
            println!(
                " {candle:>10.0} {:>7.2}x {:>11.2} {:>13.2}",
                candle / best,
                macs / best,
                macs / candle
            );
        }
    }
}

/// Our packed and row-major paths of one kernel.
fn both(kernel: Kernel) -> [Ours; 2] {
    [true, false].map(|packed| Ours { kernel, packed })
}

fn main() {
    // One thread for candle's quantized matmul.
    std::env::set_var("RAYON_NUM_THREADS", "1");
    std::env::set_var("CANDLE_NUM_THREADS", "1");
    if std::env::var_os(CHILD).is_some() {
        table(
            "kernel avx2-fma; candle pinned to its ggml-standard AVX2 path (MISTRALRS_FORCE_AVX2=1)",
            &both(Kernel::Avx2Fma),
        );
        return;
    }
    std::env::remove_var("MISTRALRS_FORCE_AVX2");
    println!("matvec, one thread, activation quantization included; median of {ROUNDS} alternating rounds\n");
    let pin = std::env::var("DRIVELM_KERNEL").ok();
    let kernels =
        Kernel::selection(pin.as_deref()).unwrap_or_else(|e| panic!("DRIVELM_KERNEL: {e}"));
    for kernel in kernels {
        if kernel == Kernel::Avx2Fma {
            // candle reads its pin once per process: the AVX2 table runs in a child.
            let me = std::env::current_exe().expect("own path");
            let status = std::process::Command::new(me)
                .env(CHILD, "1")
                .env("MISTRALRS_FORCE_AVX2", "1")
                .status()
                .expect("run the pinned comparison");
            assert!(status.success());
        } else {
            table(
                &format!(
                    "kernel {}; candle with its default kernels for this CPU",
                    kernel.name()
                ),
                &both(kernel),
            );
        }
        println!();
    }
}
