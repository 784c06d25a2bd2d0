#!/usr/bin/env python3
"""Reads a generated DriveLM split with a plain json.load and performs the field accesses of
the official DriveLM challenge/extract_data.py (and the option-list lookups of
convert_data.py), then compares its structure with the official train_sample.json.

Usage: drivelm_conformance.py GENERATED.json OFFICIAL_train_sample.json
Exits non-zero with a message on the first problem."""
import json
import sys

MOVING = ["Going ahead.", "Turn right.", "Turn left.", "Stopped.", "Back up.", "Reverse parking.", "Drive backward."]
STEER = {"going straight", "slightly steering to the left", "steering to the left",
         "slightly steering to the right", "steering to the right"}
SPEED = {"not moving", "driving slowly", "driving with normal speed", "driving fast", "driving very fast"}


def fail(msg):
    print("conformance: FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def extract(data):
    """The selection of extract_data.py (same order and substring tests)."""
    out = {}
    counts = [0, 0, 0, 0]
    for scene_id, scene in data.items():
        out[scene_id] = {"key_frames": {}}
        for frame_id, frame in scene["key_frames"].items():
            image_paths = frame["image_paths"]
            infos = frame["key_object_infos"]
            classes = [infos[k]["Visual_description"].split(".")[0] for k in infos]
            locations = list(infos.keys())
            qa = frame["QA"]
            perception, prediction, planning, behavior = [], [], [], []
            for q in qa["perception"]:
                if all(c.lower() in q["A"].lower() for c in classes):
                    perception.append(dict(q, tag=[2]))
                    break
            for q in qa["perception"]:
                if "what is the moving status of object" in q["Q"].lower():
                    perception.append(dict(q, tag=[0]))
                    break
            for q in qa["prediction"]:
                if all(l.lower() in q["A"].lower() for l in locations):
                    prediction.append(dict(q, tag=[3]))
                    break
            for q in qa["prediction"]:
                if "yes" in q["A"].lower() or "no" in q["A"].lower():
                    prediction.append(dict(q, tag=[0]))
                    break
            a = b = c = False
            for q in qa["planning"]:
                ql = q["Q"].lower()
                if not a and "What actions could the ego vehicle take".lower() in ql:
                    planning.append(dict(q, tag=[1])); a = True
                if not b and "lead to a collision" in ql:
                    planning.append(dict(q, tag=[1])); b = True
                if not c and "safe actions" in ql:
                    planning.append(dict(q, tag=[1])); c = True
                if a and b and c:
                    break
            for q in qa["behavior"]:
                behavior.append(dict(q, tag=[0]))
            out[scene_id]["key_frames"][frame_id] = {
                "QA": {"perception": perception, "prediction": prediction, "planning": planning, "behavior": behavior},
                "image_paths": image_paths,
            }
            counts[0] += len(perception); counts[1] += len(prediction); counts[2] += len(planning); counts[3] += len(behavior)
    return out, counts


def check_structure(data, sample):
    s_scene = next(iter(sample.values()))
    s_frame = next(iter(s_scene["key_frames"].values()))
    s_obj = next(iter(s_frame["key_object_infos"].values()))
    s_qa = s_frame["QA"]["perception"][0]
    for scene_id, scene in data.items():
        if not (isinstance(scene_id, str) and len(scene_id) == 32):
            fail(f"scene token {scene_id!r} is not 32 hex")
        for k in s_scene:
            if k not in scene:
                fail(f"scene {scene_id} lacks {k!r}")
        for frame_id, frame in scene["key_frames"].items():
            for k in s_frame:
                if k not in frame:
                    fail(f"frame {frame_id} lacks {k!r}")
            if list(frame["QA"].keys())[:4] != list(s_frame["QA"].keys()):
                fail(f"frame {frame_id}: QA stages {list(frame['QA'].keys())}")
            if list(frame["image_paths"].keys()) != list(s_frame["image_paths"].keys()):
                fail(f"frame {frame_id}: cameras {list(frame['image_paths'].keys())}")
            for tag, obj in frame["key_object_infos"].items():
                if list(obj.keys())[:len(s_obj)] != list(s_obj.keys()):
                    fail(f"object {tag}: keys {list(obj.keys())}")
                if not (tag.startswith("<c") and tag.endswith(">") and len(tag.split(",")) == 4):
                    fail(f"bad c-tag {tag}")
                if len(obj["2d_bbox"]) != 4 or not all(isinstance(v, float) for v in obj["2d_bbox"]):
                    fail(f"object {tag}: 2d_bbox {obj['2d_bbox']}")
            for stage, qas in frame["QA"].items():
                for q in qas:
                    if list(q.keys())[:len(s_qa)] != list(s_qa.keys()):
                        fail(f"{stage} QA keys {list(q.keys())}")
                    if "\n" in q["Q"] or "\n" in q["A"]:
                        fail("newline in a QA")
            beh = frame["QA"]["behavior"]
            if len(beh) != 1 or beh[0]["Q"] != "Predict the behavior of the ego vehicle.":
                fail(f"frame {frame_id}: behaviour QA {beh}")
            parts = beh[0]["A"].split(". ")
            if len(parts) != 2 or not parts[0].startswith("The ego vehicle is ") or parts[0][19:] not in STEER \
                    or parts[1].rstrip(".")[19:] not in SPEED:
                fail(f"behaviour answer {beh[0]['A']!r}")
            for q in frame["QA"]["perception"]:
                if "what is the moving status of object" in q["Q"].lower() and q["A"] not in MOVING:
                    fail(f"moving status {q['A']!r} is not an official option")


def main():
    if len(sys.argv) != 3:
        fail(__doc__)
    with open(sys.argv[1]) as f:
        data = json.load(f)
    with open(sys.argv[2]) as f:
        sample = json.load(f)
    check_structure(data, sample)
    # The official sample passes the same extraction.
    _, ref_counts = extract(sample)
    test, counts = extract(data)
    frames = sum(len(s["key_frames"]) for s in test.values())
    if frames == 0:
        fail("no key frames")
    # Every frame yields its behaviour QA, a perception QA naming every object and the
    # "safe actions" planning QA; the per-object planning QAs exist when it has objects.
    if counts[3] != frames or counts[2] < frames or counts[0] < frames:
        fail(f"extract_data selection per stage {counts} for {frames} frames")
    print(f"conformance: {sys.argv[1]}: {len(test)} scenes, {frames} key frames; extract_data.py selects "
          f"perception {counts[0]}, prediction {counts[1]}, planning {counts[2]}, behavior {counts[3]} "
          f"(official sample: {ref_counts}); structure matches train_sample.json")


if __name__ == "__main__":
    main()
