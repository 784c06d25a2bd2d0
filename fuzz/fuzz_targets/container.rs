//! The model container parser on arbitrary bytes. When the first byte is odd, the CRC
//! trailer is recomputed first, so that the fuzzer reaches every structural check behind
//! the checksum; a container that parses is then walked completely.
#![no_main]

use drivelm_core::container::Container;
use drivelm_core::container::CRC32;
use drivelm_core::quant::Kernel;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    if mode & 1 == 1 && bytes.len() >= 8 {
        let n = bytes.len();
        let crc = CRC32.checksum(&bytes[..n - 4]);
        bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
    }
    if let Ok(c) = Container::parse(&bytes) {
        let _ = c.tokenizer();
        for p in c.params() {
            let _ = (c.param_u32(p.name), c.param_f32(p.name));
        }
        for t in c.tensors() {
            assert!(c.tensor(t.name).is_ok());
            if let Ok(m) = t.as_matrix() {
                let x = vec![0.5f32; m.cols()];
                let mut scratch = vec![0u8; m.scratch_bytes()];
                let mut out = vec![0.0f32; m.rows()];
                for k in Kernel::ALL {
                    let _ = m.matvec_with(k, &x, &mut scratch, &mut out);
                }
            }
            if let Ok(v) = t.as_vector() {
                let mut out = vec![0.0f32; v.len()];
                let _ = v.to_f32(&mut out);
            }
        }
    }
});
