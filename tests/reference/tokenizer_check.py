"""The local model's tokenizer.json read by Hugging Face's Python `tokenizers`: it must
encode every text to the ids `drivelm tokenize` gives, and decode them back to the text.

    python tokenizer_check.py TOKENIZER.json TEXTS.json RUST_IDS.json
"""
import json
import sys

import tokenizers


def main() -> int:
    path, texts_path, ids_path = sys.argv[1:4]
    tok = tokenizers.Tokenizer.from_file(path)
    texts = json.load(open(texts_path, encoding="utf-8"))
    rust = json.load(open(ids_path, encoding="utf-8"))
    if len(rust) != len(texts):
        print(f"tokenizer: {len(rust)} id lists for {len(texts)} texts", file=sys.stderr)
        return 1
    bad = 0
    tokens = 0
    for i, (text, want) in enumerate(zip(texts, rust)):
        got = tok.encode(text, add_special_tokens=False).ids
        tokens += len(got)
        back = tok.decode(got, skip_special_tokens=False)
        if got != want or back != text:
            bad += 1
            if bad <= 3:
                print(f"tokenizer: text {i} {text[:60]!r}: python {got[:12]} rust {want[:12]}, "
                      f"decodes back {back == text}", file=sys.stderr)
    print(f"tokenizers {tokenizers.__version__}: {len(texts)} texts, {tokens} tokens, "
          f"vocabulary {tok.get_vocab_size()}, {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
