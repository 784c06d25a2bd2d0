//! Which type each tensor gets.
//!
//! Order of decision: the first `--rule PATTERN=DTYPE` whose glob matches the tensor name;
//! else vectors (rank 1, e.g. norm weights and biases) stay in full precision (f32): they
//! are tiny and their error scales every activation; else a tensor whose last dimension is
//! a multiple of 32 and whose rank is 2 gets the default `--dtype`; anything else keeps
//! f16 or f32 (bf16 widens to f32, which holds its range).

use drivelm_core::quant::{DType, BLOCK};

/// The input's element type, as far as the policy cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputDType {
    /// 32-bit float.
    F32,
    /// 16-bit float.
    F16,
    /// bfloat16.
    Bf16,
    /// Already block-quantized (GGUF input).
    Quantized(DType),
}

/// A name rule.
#[derive(Debug, Clone)]
pub struct Rule {
    pattern: glob::Pattern,
    text: String,
    dtype: DType,
}

/// A type choice and the reason for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Choice {
    /// The chosen type.
    pub dtype: DType,
    /// Why (shown in the report).
    pub reason: String,
}

/// The per-tensor type policy.
#[derive(Debug, Clone)]
pub struct Policy {
    default: DType,
    rules: Vec<Rule>,
}

fn parse_dtype(s: &str) -> anyhow::Result<DType> {
    DType::from_name(s)
        .ok_or_else(|| anyhow::anyhow!("unknown dtype `{s}` (use q4_0, q8_0, f16 or f32)"))
}

impl Policy {
    /// A policy whose default for quantizable matrices is `default`.
    pub fn new(default: DType) -> Self {
        Policy {
            default,
            rules: Vec::new(),
        }
    }

    /// Parses a default type name.
    pub fn from_name(default: &str) -> anyhow::Result<Self> {
        parse_dtype(default).map(Policy::new)
    }

    /// Adds a rule `PATTERN=DTYPE` (glob over tensor names, e.g. `*embed*=f16`).
    pub fn with_rule(mut self, rule: &str) -> anyhow::Result<Self> {
        let (pattern, dtype) = rule
            .rsplit_once('=')
            .ok_or_else(|| anyhow::anyhow!("rule `{rule}`: expected PATTERN=DTYPE"))?;
        let dtype = parse_dtype(dtype.trim()).map_err(|e| anyhow::anyhow!("rule `{rule}`: {e}"))?;
        let pattern = glob::Pattern::new(pattern.trim())
            .map_err(|e| anyhow::anyhow!("rule `{rule}`: bad pattern: {e}"))?;
        self.rules.push(Rule {
            pattern,
            text: rule.to_string(),
            dtype,
        });
        Ok(self)
    }

    /// The type for a tensor.
    pub fn choose(&self, name: &str, shape: &[usize], input: InputDType) -> anyhow::Result<Choice> {
        let block_aligned = shape.last().is_some_and(|d| d % BLOCK == 0);
        if let Some(rule) = self.rules.iter().find(|r| r.pattern.matches(name)) {
            if rule.dtype.is_quantized() && !block_aligned {
                anyhow::bail!(
                    "tensor `{name}` (shape {shape:?}): rule `{}` asks for {} but the last \
                     dimension is not a multiple of 32",
                    rule.text,
                    rule.dtype.name()
                );
            }
            return Ok(Choice {
                dtype: rule.dtype,
                reason: format!("rule {}", rule.text),
            });
        }
        let keep = |why: &str| Choice {
            dtype: match input {
                InputDType::F16 => DType::F16,
                _ => DType::F32,
            },
            reason: why.to_string(),
        };
        Ok(if shape.len() == 1 {
            Choice {
                dtype: DType::F32,
                reason: "vector".into(),
            }
        } else if shape.len() == 2 && block_aligned {
            Choice {
                dtype: self.default,
                reason: "matrix".into(),
            }
        } else if shape.len() != 2 {
            keep("not a matrix")
        } else {
            keep("last dim not a multiple of 32")
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_rules() {
        let p = Policy::from_name("q4_0")
            .unwrap()
            .with_rule("tok_embed*=f16")
            .unwrap();
        let c = |n: &str, s: &[usize]| p.choose(n, s, InputDType::F32).unwrap().dtype;
        assert_eq!(c("layers.0.wq", &[64, 64]), DType::Q4_0);
        assert_eq!(c("tok_embedding", &[512, 64]), DType::F16);
        assert_eq!(c("norm.weight", &[64]), DType::F32);
        assert_eq!(c("odd", &[64, 48]), DType::F32);
        assert_eq!(
            p.choose("odd", &[64, 48], InputDType::F16).unwrap().dtype,
            DType::F16
        );
        assert!(Policy::from_name("q5_1").is_err());
        assert!(Policy::new(DType::F32).with_rule("x").is_err());
        let strict = Policy::new(DType::F32).with_rule("odd=q8_0").unwrap();
        let err = strict
            .choose("odd", &[2, 48], InputDType::F32)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("odd") && err.contains("multiple of 32"),
            "{err}"
        );
    }
}
