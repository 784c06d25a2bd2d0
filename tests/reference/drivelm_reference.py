"""Reference side of the DriveLM-RS conformance checks (our own harness, not the official code).

It follows the algorithm of the official challenge/evaluation.py step by step (prediction
ids, the graph rule, accuracy, ChatGPT score, match F1, the final score) and computes the
caption metrics with the real COCO caption evaluator from PyPI (pycocoevalcap 1.2: the Java
PTBTokenizer, Bleu, Rouge, Cider), exactly as the bckim92 language_evaluation wrapper that
the official script uses calls it. Judge scores are read from a drivelm judge cache folder
(the same files `drivelm eval --judge-cache` reads), so both sides use the same scores.

Commands:
  score PRED GT CACHE MODEL          print the reference figures as JSON
  derive PRED GT OUTDIR              write derived prediction files
  inject PRED GT CACHE MODEL         write deterministic judge replies for every prompt
  tokcheck BIN SHARED CASES          differential test of `BIN` (our tokenizer) vs the jar
  compare BIN PRED GT CACHE MODEL    run `BIN eval` and the reference, compare to 1e-9
  meteor BIN PRED GT                 compare `BIN eval --meteor-jar` with pycocoevalcap's Meteor
  replicate PRED GT N OUTDIR         write N renamed copies of every scene (benchmark input)
  timeit BIN PRED GT CACHE MODEL RUNS  time `BIN eval` and the reference side by side
"""
import hashlib
import json
import os
import random
import re
import subprocess
import sys
import time

import numpy as np

SYSTEM = "an evaluator who rates my answer based on the correct answer"
INSTRUCTION = ("Rate my answer based on the correct answer out of 100, with higher scores indicating that the "
               "answer is closer to the correct answer, and you should be accurate to single digits like 62, 78, "
               "41,etc. Output the number only")


def user_message(answer, gt):
    return INSTRUCTION + "This is the correct answer: " + gt + "This is my answer: " + answer


def cache_path(cache, model, user):
    key = hashlib.sha256(b"\0".join(x.encode() for x in (model, SYSTEM, user))).hexdigest()
    return os.path.join(cache, key[:2], key + ".json")


def judge(cache, model, answer, gt):
    """The reply stored for this request, as float() reads it (as the official script does)."""
    path = cache_path(cache, model, user_message(answer, gt))
    with open(path) as f:
        return float(json.load(f)["reply"])


def nums(text):
    return [float(x) for x in re.findall(r"\d+\.\d+", text)]


def match(answer, gt):
    a = nums(answer)
    if len(a) % 2:
        a = a[:-1]
    pred = np.array(a).reshape(-1, 2)
    gts = np.array(nums(gt)).reshape(-1, 2)
    n = len(gts)
    matched, tp, fp = [], 0, 0
    for p in pred:
        best, best_i = float("inf"), None
        for i, g in enumerate(gts):
            d = np.sum(np.abs(p - g))
            if d < best:
                best, best_i = d, i
        if best < 16:
            tp += 1
            matched.append(list(gts[best_i]))
            gts = np.delete(gts, best_i, axis=0)
        else:
            fp += 1
    precision = tp / (tp + fp + 1e-8)
    recall = tp / (tp + (n - tp) + 1e-8)
    return matched, 2 * precision * recall / (precision + recall + 1e-8)


def walk(pred_file, gt_file):
    """(tags, question, answer, gt, scored) of every QA, in the official order."""
    preds = {p["id"]: p for p in json.load(open(pred_file))}
    gt = json.load(open(gt_file))
    out = []
    for scene, s in gt.items():
        for frame, f in s["key_frames"].items():
            qas = f["QA"]["perception"] + f["QA"]["prediction"] + f["QA"]["planning"] + f["QA"]["behavior"]
            graph = []
            for i, qa in enumerate(qas):
                answer = preds[f"{scene}_{frame}_{i}"]["answer"]
                if i == 0:
                    graph, _ = match(answer, qa["A"])
                    ok = True
                else:
                    q = np.array(nums(qa["Q"])).reshape(-1, 2)
                    ok = all(list(p) in graph for p in q)
                out.append((qa["tag"], qa["Q"], answer, qa["A"], ok))
    return out


def language(answers, gts):
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.cider.cider import Cider
    refs = {i: [{"caption": g.replace("_UNK", "_UNKNOWN")}] for i, g in enumerate(gts)}
    hyps = {i: [{"caption": a}] for i, a in enumerate(answers)}
    tok = PTBTokenizer()
    refs, hyps = tok.tokenize(refs), tok.tokenize(hyps)
    out = {}
    bleu, _ = Bleu(4).compute_score(refs, hyps, verbose=0)
    for k in range(4):
        out[f"Bleu_{k + 1}"] = bleu[k]
    out["ROUGE_L"], _ = Rouge().compute_score(refs, hyps)
    out["CIDEr"], _ = Cider().compute_score(refs, hyps)
    return {k: float(v) for k, v in out.items()}


def score(pred_file, gt_file, cache, model):
    items = walk(pred_file, gt_file)
    acc = [1.0 if a == g else 0.0 for t, q, a, g, ok in items if ok and 0 in t]
    gpt = [(a, g) for t, q, a, g, ok in items if ok and 1 in t]
    lang = [(a, g) for t, q, a, g, ok in items if ok and 2 in t]
    mat = [(a, g) for t, q, a, g, ok in items if ok and 3 in t]
    r = {"accuracy": sum(acc) / len(acc)}
    r["chatgpt"] = sum(judge(cache, model, a, g) for a, g in gpt) / len(gpt)
    r["language"] = language([a for a, _ in lang], [g for _, g in lang])
    f1 = [match(a, g)[1] * 100 for a, g in mat]
    r["match_f1"] = sum(f1) / len(f1)
    r["match_chatgpt"] = sum(judge(cache, model, a, g) for a, g in mat) / len(mat)
    r["match"] = (r["match_f1"] + r["match_chatgpt"]) / 2.0
    lscore = 0
    for i, k in enumerate(r["language"]):
        v = r["language"][k]
        lscore += v / 4. / 3. if i < 4 else (v / 3. if i == 4 else v / 10. / 3.)
    r["language_score"] = lscore
    parts = [r["chatgpt"] / 100., lscore, r["match"] / 100., r["accuracy"]]
    r["final_score"] = sum(x * w for x, w in zip(parts, [0.4, 0.2, 0.2, 0.2]))
    r["scored"] = {str(t): sum(1 for it in items if it[4] and t in it[0]) for t in range(4)}
    return r


def inject(pred_file, gt_file, cache, model):
    """A reply for every judge prompt the evaluation can need: a number from the prompt's hash."""
    n = 0
    for t, q, a, g, ok in walk(pred_file, gt_file):
        if 1 in t or 3 in t:
            user = user_message(a, g)
            path = cache_path(cache, model, user)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            reply = str(int(hashlib.sha256(user.encode()).hexdigest(), 16) % 101)
            with open(path, "w") as f:
                json.dump({"model": model, "system": SYSTEM, "user": user, "reply": reply}, f)
            n += 1
    return n


def derive(pred_file, gt_file, outdir):
    """Prediction files that exercise more of the evaluation than the baseline's answers."""
    preds = json.load(open(pred_file))
    gt = json.load(open(gt_file))
    truth = {}
    for scene, s in gt.items():
        for frame, f in s["key_frames"].items():
            qas = f["QA"]["perception"] + f["QA"]["prediction"] + f["QA"]["planning"] + f["QA"]["behavior"]
            for i, qa in enumerate(qas):
                truth[f"{scene}_{frame}_{i}"] = qa["A"]
    rng = random.Random(5)
    os.makedirs(outdir, exist_ok=True)

    def write(name, answers):
        out = [dict(p, answer=a) for p, a in zip(preds, answers)]
        path = os.path.join(outdir, name + ".json")
        with open(path, "w") as f:
            json.dump(out, f, indent=2)
        return path

    oracle = [truth[p["id"]] for p in preds]

    def perturb(text):
        # Jitter coordinates (some within the 16 px match radius, some outside), drop and
        # swap words, change case: every metric and the graph rule see partial matches.
        def jitter(m):
            v = float(m.group(0)) + rng.choice([0.0, 0.0, 3.5, -7.25, 12.0, 40.0])
            return f"{abs(v):.1f}"
        text = re.sub(r"\d+\.\d+", jitter, text)
        words = text.split(" ")
        words = [w for w in words if rng.random() > 0.15]
        if len(words) > 3 and rng.random() < 0.5:
            i = rng.randrange(len(words) - 1)
            words[i], words[i + 1] = words[i + 1], words[i]
        out = " ".join(words)
        return out.upper() if rng.random() < 0.1 else out

    answers = [p["answer"] for p in preds]
    shuffled = answers[:]
    rng.shuffle(shuffled)
    emptied = [("" if rng.random() < 0.4 else a) for a in oracle]
    files = [
        write("oracle", oracle),
        write("perturbed", [perturb(a) for a in oracle]),
        write("shuffled", shuffled),
        write("emptied", emptied),
        write("mixed", [a if rng.random() < 0.5 else b for a, b in zip(oracle, answers)]),
    ]
    print("\n".join(files))


def jar_lines(text):
    from pycocoevalcap.tokenizer import ptbtokenizer
    jar_dir = os.path.dirname(os.path.abspath(ptbtokenizer.__file__))
    jar = os.path.join(jar_dir, ptbtokenizer.STANFORD_CORENLP_3_4_1_JAR)
    tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"drivelm-ptb-{os.getpid()}.txt")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    try:
        out = subprocess.run(["java", "-cp", jar, "edu.stanford.nlp.process.PTBTokenizer",
                              "-preserveLines", "-lowerCase", tmp], capture_output=True, check=True)
    finally:
        os.remove(tmp)
    return out.stdout.decode("utf-8").split("\n")


def tokcheck(binary, shared, cases_file):
    texts = []
    for name in ["train_sample.json", "test.json", "test_eval.json"]:
        for s in json.load(open(os.path.join(shared, name))).values():
            for f in s["key_frames"].values():
                for stage in f["QA"].values():
                    for qa in stage:
                        texts += [qa["Q"], qa["A"]]
                for o in (f.get("key_object_infos") or {}).values():
                    texts.append(o["Visual_description"])
    for p in json.load(open(os.path.join(shared, "output.json"))):
        texts += [p["question"], p["gt_answer"], p["answer"]]
    texts = list(dict.fromkeys(texts))
    crafted = json.load(open(cases_file))["captions"]
    rng = random.Random(1)
    pieces = sorted(set(w for c in crafted for w in re.split(r"(\s+)", c) if w)) + ["\r", "\u2028", "\x0b", "\n", " "]
    fuzz = ["".join(rng.choice(pieces) for _ in range(rng.randint(0, 14))) for _ in range(3000)]
    total = 0
    for label, group in [("shared files", texts), ("crafted cases", crafted), ("fuzzed strings", fuzz)]:
        text = "\n".join(t.replace("\n", " ") for t in group)
        want = jar_lines(text)
        got = subprocess.run([binary], input=text.encode("utf-8"), capture_output=True, check=True).stdout.decode("utf-8").split("\n")
        bad = [i for i in range(max(len(want), len(got))) if i >= len(want) or i >= len(got) or want[i] != got[i]]
        print(f"tokenizer vs jar, {label}: {len(group)} strings, {len(want)} lines, {len(bad)} differ")
        for i in bad[:5]:
            print("  line", i, "jar:", repr(want[i] if i < len(want) else None), "ours:", repr(got[i] if i < len(got) else None))
        total += len(bad)
    return total


def compare(binary, pred_file, gt_file, cache, model):
    ref = score(pred_file, gt_file, cache, model)
    out = subprocess.run([binary, "eval", "--pred", pred_file, "--gt", gt_file, "--json",
                          "--judge-cache", cache, "--judge-model", model], capture_output=True)
    if out.returncode != 0:
        print(out.stderr.decode())
        return 1
    ours = json.loads(out.stdout)["challenge"]
    lang = ours["language"]
    mine = {"accuracy": ours["accuracy"], "chatgpt": ours["chatgpt"],
            "Bleu_1": lang["Bleu"][0], "Bleu_2": lang["Bleu"][1], "Bleu_3": lang["Bleu"][2],
            "Bleu_4": lang["Bleu"][3], "ROUGE_L": lang["ROUGE_L"], "CIDEr": lang["CIDEr"],
            "match_f1": ours["match_f1"], "match_chatgpt": ours["match_chatgpt"], "match": ours["match"],
            "language_score": ours["language_score"], "final_score": ours["final_score"]}
    theirs = dict(ref, **ref["language"])
    failed = 0
    worst = 0.0
    for k, v in mine.items():
        d = abs(v - theirs[k]) if v is not None else float("inf")
        worst = max(worst, d)
        if not d <= 1e-9:
            failed += 1
            print(f"  MISMATCH {k}: drivelm {v!r} reference {theirs[k]!r}")
    counts = {str(i): ours["counts"][i]["scored"] for i in range(4)}
    if counts != ref["scored"]:
        failed += 1
        print(f"  MISMATCH scored counts: drivelm {counts} reference {ref['scored']}")
    exact = sum(1 for k, v in mine.items() if v == theirs[k])
    print(f"{os.path.basename(pred_file)}: {len(mine)} figures, max |diff| {worst:.3g}, "
          f"{exact} bit-identical, scored per tag {counts}, final {mine['final_score']!r}"
          + ("" if failed == 0 else f", {failed} MISMATCHES"))
    return failed


def meteor(binary, pred_file, gt_file):
    """METEOR of the scored tag-2 answers: pycocoevalcap's Meteor on the PTB-tokenised
    captions (as COCOEvalCap runs it) against `drivelm eval --meteor-jar` with the same jar."""
    from pycocoevalcap.meteor import meteor as meteor_mod
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer
    items = walk(pred_file, gt_file)
    lang = [(a, g) for t, q, a, g, ok in items if ok and 2 in t]
    refs = {i: [{"caption": g.replace("_UNK", "_UNKNOWN")}] for i, (_, g) in enumerate(lang)}
    hyps = {i: [{"caption": a}] for i, (a, _) in enumerate(lang)}
    tok = PTBTokenizer()
    refs, hyps = tok.tokenize(refs), tok.tokenize(hyps)
    want, _ = meteor_mod.Meteor().compute_score(refs, hyps)
    jar = os.path.join(os.path.dirname(os.path.abspath(meteor_mod.__file__)), meteor_mod.METEOR_JAR)
    out = subprocess.run([binary, "eval", "--pred", pred_file, "--gt", gt_file, "--json", "--meteor-jar", jar],
                         capture_output=True)
    if out.returncode != 0:
        print(out.stderr.decode())
        return 1
    got = json.loads(out.stdout)["paper"]["meteor"]
    same = got == want
    print(f"METEOR {os.path.basename(pred_file)}: drivelm {got!r} reference {want!r}"
          + ("" if same else "  MISMATCH"))
    return 0 if same else 1


def replicate(pred_file, gt_file, n, outdir):
    preds = json.load(open(pred_file))
    gt = json.load(open(gt_file))
    big_gt, big_preds = {}, []
    for k in range(int(n)):
        for scene, s in gt.items():
            big_gt[f"{scene}r{k}"] = s
        for p in preds:
            scene, rest = p["id"].split("_", 1)
            big_preds.append(dict(p, id=f"{scene}r{k}_{rest}"))
    os.makedirs(outdir, exist_ok=True)
    with open(os.path.join(outdir, "test_eval.json"), "w") as f:
        json.dump(big_gt, f, indent=4)
    with open(os.path.join(outdir, "output.json"), "w") as f:
        json.dump(big_preds, f, indent=4)


def timeit(binary, pred_file, gt_file, cache, model, runs):
    """Wall time of whole processes, side by side: RUNS rounds, each timing the reference
    once and then `drivelm eval` five times back to back (it takes milliseconds: more runs
    cost nothing and steady the estimate, and back-to-back runs are how a benchmark tool
    such as hyperfine times short commands; an idle pause before a run slows it, the CPU
    having gone cold). Prints best and median of each, and their ratios."""
    ours_cmd = [binary, "eval", "--pred", pred_file, "--gt", gt_file, "--json", "--judge-cache", cache, "--judge-model", model]
    ref_cmd = [sys.executable, os.path.abspath(__file__), "score", pred_file, gt_file, cache, model]
    times = {"drivelm": [], "reference": []}
    for _ in range(int(runs)):
        for name, cmd, reps in [("reference", ref_cmd, 1), ("drivelm", ours_cmd, 5)]:
            for _ in range(reps):
                t = time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True)
                times[name].append(time.perf_counter() - t)
    best = {k: min(v) for k, v in times.items()}
    median = {k: float(np.median(v)) for k, v in times.items()}
    print(f"drivelm eval: best {best['drivelm'] * 1000:.1f} ms, median {median['drivelm'] * 1000:.1f} ms "
          f"({len(times['drivelm'])} runs)   reference (Python + Java): best {best['reference'] * 1000:.1f} ms, "
          f"median {median['reference'] * 1000:.1f} ms ({len(times['reference'])} runs)")
    print(f"ratio {best['reference'] / best['drivelm']:.1f}x (best to best), "
          f"{median['reference'] / median['drivelm']:.1f}x (median to median)")


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "score":
        print(json.dumps(score(*args)))
    elif cmd == "inject":
        print(inject(*args))
    elif cmd == "derive":
        derive(*args)
    elif cmd == "tokcheck":
        sys.exit(1 if tokcheck(*args) else 0)
    elif cmd == "compare":
        sys.exit(1 if compare(*args) else 0)
    elif cmd == "meteor":
        sys.exit(meteor(*args))
    elif cmd == "replicate":
        replicate(*args)
    elif cmd == "timeit":
        timeit(*args)
    else:
        sys.exit(f"unknown command {cmd}")
