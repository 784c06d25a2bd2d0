//! METEOR 1.5 through its reference Java implementation, driven as the COCO caption
//! evaluator drives it (`pycocoevalcap/meteor/meteor.py`).
//!
//! The jar runs as `java -jar -Xmx2G meteor-1.5.jar - - -stdio -l en -norm` in its own
//! folder (it loads `data/paraphrase-en.gz` from there). It gets one
//! `SCORE ||| reference ||| hypothesis` line per caption and answers each with a line of
//! statistics; then one `EVAL ||| stats ||| ...` line, answered with each caption's score
//! and the corpus score. Inputs are the tokenised captions.

use anyhow::{anyhow, bail, Context, Result};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};

/// Corpus METEOR and the per-caption scores.
pub fn meteor(jar: &Path, hypotheses: &[&str], references: &[&str]) -> Result<(f64, Vec<f64>)> {
    if !jar.is_file() {
        bail!("{}: METEOR jar not found", jar.display());
    }
    let dir = match jar.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = jar
        .file_name()
        .ok_or_else(|| anyhow!("{}: not a file name", jar.display()))?;
    let mut child = Command::new("java")
        .args(["-jar", "-Xmx2G"])
        .arg(name)
        .args(["-", "-", "-stdio", "-l", "en", "-norm"])
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("cannot start `java` for METEOR (is a Java runtime installed?)")?;
    let result = (|| -> Result<(f64, Vec<f64>)> {
        let mut stdin = child.stdin.take().ok_or_else(|| anyhow!("no stdin"))?;
        let mut stdout = BufReader::new(child.stdout.take().ok_or_else(|| anyhow!("no stdout"))?);
        let mut read_line = |what: &str| -> Result<String> {
            let mut line = String::new();
            if stdout.read_line(&mut line)? == 0 {
                bail!("METEOR ended before sending {what}");
            }
            Ok(line.trim().to_string())
        };
        let mut eval = String::from("EVAL");
        for (h, r) in hypotheses.iter().zip(references) {
            // The evaluator cleans the hypothesis only.
            let h = h.replace("|||", "").replace("  ", " ");
            writeln!(stdin, "SCORE ||| {r} ||| {h}")?;
            stdin.flush()?;
            let stats = read_line("statistics")?;
            eval.push_str(" ||| ");
            eval.push_str(&stats);
        }
        writeln!(stdin, "{eval}")?;
        stdin.flush()?;
        let parse = |s: String| -> Result<f64> {
            s.parse::<f64>()
                .map_err(|_| anyhow!("METEOR sent {s:?} where a score was expected"))
        };
        let mut each = Vec::with_capacity(hypotheses.len());
        for _ in 0..hypotheses.len() {
            each.push(parse(read_line("a caption score")?)?);
        }
        let corpus = parse(read_line("the corpus score")?)?;
        drop(stdin);
        Ok((corpus, each))
    })();
    let _ = child.kill();
    let _ = child.wait();
    result
}
