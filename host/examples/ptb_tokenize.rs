//! Tokenises standard input as `java edu.stanford.nlp.process.PTBTokenizer -preserveLines
//! -lowerCase` (Stanford CoreNLP 3.4.1) does, without Java:
//! `cargo run --release -p drivelm --example ptb_tokenize < captions.txt`.

use std::io::{Read, Write};

fn main() -> std::io::Result<()> {
    let mut text = String::new();
    std::io::stdin().read_to_string(&mut text)?;
    let lines = drivelm::eval::ptb::tokenize_lines(&text);
    let mut out = std::io::stdout().lock();
    out.write_all(lines.join("\n").as_bytes())?;
    out.flush()
}
