"""Checks a running `drivelm` server with the official OpenAI Python client (conformance).

Usage:
  openai_client_check.py BASE_URL EXPECTED [--prompt TEXT] [--model NAME]

BASE_URL is the API root, e.g. http://127.0.0.1:8000/v1. The script sends one user message
holding a text part (the prompt) and an image part (a small PNG built here, as a base64 data
URL), once as an ordinary request and once streamed, and checks that both answers are exactly
EXPECTED; it also checks that GET /models lists a model. Any mismatch or error exits non-zero
with a message saying which check failed.
"""
import argparse
import base64
import struct
import sys
import zlib

from openai import OpenAI


def png(width, height):
    """An RGB PNG of a colour gradient, built from its chunks (PNG spec, ISO/IEC 15948)."""
    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    rows = b""
    for y in range(height):
        rows += b"\x00"  # filter type 0 (none) before each row
        for x in range(width):
            rows += bytes((x * 255 // max(width - 1, 1), y * 255 // max(height - 1, 1), 128))
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB, no interlace
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows))
            + chunk(b"IEND", b""))


def fail(what, got, want):
    sys.exit(f"openai_client_check: {what}: got {got!r}, expected {want!r}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("base_url")
    ap.add_argument("expected", help="the exact answer the server must give")
    ap.add_argument("--prompt", default="What are the important objects in the current scene?")
    ap.add_argument("--model", default="drivelm")
    args = ap.parse_args()

    # A local server needs no key, but the client insists on one; retries are off so that a
    # failure shows at once.
    client = OpenAI(base_url=args.base_url, api_key="unused", max_retries=0, timeout=60)
    image = "data:image/png;base64," + base64.b64encode(png(16, 9)).decode("ascii")
    messages = [{"role": "user", "content": [
        {"type": "text", "text": args.prompt},
        {"type": "image_url", "image_url": {"url": image}},
    ]}]

    try:
        reply = client.chat.completions.create(model=args.model, messages=messages, temperature=0)
        if reply.choices[0].message.content != args.expected:
            fail("chat.completions.create content", reply.choices[0].message.content, args.expected)
        if reply.choices[0].finish_reason != "stop":
            fail("finish_reason", reply.choices[0].finish_reason, "stop")
        if reply.model != args.model:
            fail("model echoed in the reply", reply.model, args.model)

        models = [m.id for m in client.models.list()]
        if not models:
            fail("models.list()", models, "at least one model")

        parts, finish = [], None
        for chunk in client.chat.completions.create(model=args.model, messages=messages, stream=True):
            for choice in chunk.choices:
                parts.append(choice.delta.content or "")
                finish = choice.finish_reason or finish
        if "".join(parts) != args.expected:
            fail("streamed content", "".join(parts), args.expected)
        if finish != "stop":
            fail("streamed finish_reason", finish, "stop")
    except Exception as e:  # the client's errors name the status and the server's message
        sys.exit(f"openai_client_check: request to {args.base_url} failed: {type(e).__name__}: {e}")

    print(f"openai_client_check: {args.base_url}: plain, streamed and models.list() agree "
          f"({len(args.expected)} characters; models {models})")


if __name__ == "__main__":
    main()
