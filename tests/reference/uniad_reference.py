#!/usr/bin/env python3
"""UniAD's planning-metric collision, ported to numpy for DriveLM-RS's conformance checks.

Written for this project from UniAD's code (OpenDriveLab/UniAD):
- the occupancy labels of `projects/mmdet3d_plugin/datasets/pipelines/occflow_label.py`
  (`GenerateOccFlowLabels.__call__`): vehicle classes only (`only_vehicle=True`), box
  corners rounded to grid indices in float32, each box drawn with `cv2.fillPoly`;
- `PlanningMetric.evaluate_single_coll` / `evaluate_coll` of
  `projects/mmdet3d_plugin/uniad/dense_heads/planning_head_plugin/planning_metrics.py`:
  the ego box rasterised once with `skimage.draw.polygon`, shifted by each waypoint,
  truncated and clipped; the waypoint cell truncated with `.long()`; steps where the ground
  truth's own box collides excluded.
torch's float32 tensor arithmetic becomes numpy float32 arithmetic; `cv2.fillPoly` and
`skimage.draw.polygon` are the real libraries (opencv-python-headless, scikit-image).

Commands:
  random OUT_DIR [--cases N] [--seed S]   write random trajectory files for `drivelm analyze`
  sweep OUT_DIR                           write the boundary sweep files
  check-analyze INPUTS ANALYZE_JSON       per-step flags of `analyze --uniad-frames` inputs
                                          against `analyze --json`'s, and its rates
  check-rows INPUTS                       each row's UniAD rates of `eval-motion
                                          --uniad-frames` inputs against the reported ones
"""

import argparse
import json
import math
import os
import random
import sys

import cv2
import numpy as np
from skimage.draw import polygon

N_FUTURE = 6
BEV = 200
# gen_dx_bx([-50, 50, 0.5], ...) and calculate_birds_eye_view_parameters: float32 tensors.
DX = np.array([0.5, 0.5], dtype=np.float32)
BX = np.array([-49.75, -49.75], dtype=np.float32)
RES = np.array([0.5, 0.5], dtype=np.float32)
START = np.array([-49.75, -49.75], dtype=np.float32)
# occflow_label.py's vehicle_classes; the simulator's `van` is a nuScenes `car`.
VEHICLE_CLASSES = {"car", "bus", "construction_vehicle", "bicycle", "motorcycle", "truck", "trailer"}
SIM_TO_NUSCENES = {"van": "car"}
REPORT_STEPS = [1, 3, 5]
# UniAD's ego box: self.H, self.W and the 0.5 m shift of evaluate_single_coll.
UNIAD_BOX = {"length": 4.084, "width": 1.85, "offset": 0.5}


def is_vehicle(cls):
    """An agent without a class counts as a vehicle (the analyze convention)."""
    if cls is None:
        return True
    return SIM_TO_NUSCENES.get(cls, cls) in VEHICLE_CLASSES


def occupancy(agents):
    """The (N_FUTURE, 200, 200) segmentation of one frame, as GenerateOccFlowLabels draws it."""
    seg = np.zeros((N_FUTURE, BEV, BEV))
    for t in range(N_FUTURE):
        for a in agents:
            corners = a["corners"][t]
            if corners is None or not is_vehicle(a.get("class")):
                continue
            c = np.array(corners, dtype=np.float32)
            poly = np.round((c - START + RES / 2.0) / RES).astype(np.int32)
            cv2.fillPoly(seg[t], [poly], 1.0)
    return seg


def ego_cells(box):
    """evaluate_single_coll's rc: the ego box rasterised by skimage.draw.polygon."""
    h, w, off = box["length"], box["width"], box["offset"]
    pts = np.array([
        [-h / 2.0 + off, w / 2.0],
        [h / 2.0 + off, w / 2.0],
        [h / 2.0 + off, -w / 2.0],
        [-h / 2.0 + off, -w / 2.0],
    ])
    pts = (pts - BX) / DX
    pts[:, [0, 1]] = pts[:, [1, 0]]
    rr, cc = polygon(pts[:, 1], pts[:, 0])
    return np.concatenate([rr[:, None], cc[:, None]], axis=-1)


def single_coll(traj, seg, rc):
    """evaluate_single_coll for one trajectory (n_future, 2) float32."""
    trajs = traj.reshape(N_FUTURE, 1, 2).copy()
    trajs[:, :, [0, 1]] = trajs[:, :, [1, 0]]
    trajs = trajs / DX
    trajs = trajs + rc
    r = np.clip(trajs[:, :, 0].astype(np.int32), 0, BEV - 1)
    c = np.clip(trajs[:, :, 1].astype(np.int32), 0, BEV - 1)
    return np.array([bool(np.any(seg[t, r[t], c[t]])) for t in range(N_FUTURE)])


def coll_flags(plan, truth, seg, rc):
    """evaluate_coll for one frame: per-step point and box flags and the excluded steps.

    The trajectories are in the frame evaluate_coll works in after its own x flip (UniAD's
    `update` flips x first, so the two flips cancel): +x right, +y forward.
    """
    plan = np.array(plan, dtype=np.float32)
    truth = np.array(truth, dtype=np.float32)
    excluded = single_coll(truth, seg, rc)
    xx, yy = plan[:, 0], plan[:, 1]
    yi = np.trunc((yy - BX[0]) / DX[0]).astype(np.int64)
    xi = np.trunc((xx - BX[1]) / DX[1]).astype(np.int64)
    inside = (yi >= 0) & (yi < BEV) & (xi >= 0) & (xi < BEV) & ~excluded
    point = np.zeros(N_FUTURE, dtype=bool)
    for t in range(N_FUTURE):
        if inside[t]:
            point[t] = seg[t, yi[t], xi[t]] != 0
    boxed = single_coll(plan, seg, rc) & ~excluded
    return point, boxed, excluded


def read_at(per_step, averaging):
    if averaging == "stp3":
        return [sum(per_step[: i + 1]) / (i + 1) for i in REPORT_STEPS]
    return [per_step[i] for i in REPORT_STEPS]


def rates(flags, averaging):
    n = len(flags)
    counts = [sum(int(f[t]) for f in flags) for t in range(N_FUTURE)]
    return read_at([c / n for c in counts], averaging)


def same(a, b):
    return a is not None and b is not None and len(a) == len(b) and all(x == y for x, y in zip(a, b))


# ---------------------------------------------------------------- case generation


def footprints():
    """Ego boxes of the random files: UniAD's, the simulator's, and boxes whose edges fall
    exactly on cell centres (skimage's edge rule)."""
    return [
        ("uniad", None),
        ("sim", {"length": 4.9, "width": 2.0, "center_offset": 1.3}),
        ("edges", {"length": 4.0, "width": 1.5, "center_offset": 0.0}),
        ("small", {"length": 1.0, "width": 0.5, "center_offset": 0.25}),
        ("long", {"length": 12.0, "width": 2.5, "center_offset": -0.75}),
    ]


def agent(rng, near, cls):
    length = rng.choice([rng.uniform(0.2, 1.0), rng.uniform(1.0, 6.0), rng.uniform(6.0, 25.0)])
    width = rng.choice([rng.uniform(0.2, 1.0), rng.uniform(1.0, 3.5)])
    x = near[0] + rng.gauss(0.0, 3.0)
    y = near[1] + rng.gauss(0.0, 3.0)
    yaw = rng.uniform(-math.pi, math.pi)
    vx, vy = rng.gauss(0.0, 2.0), rng.gauss(0.0, 2.0)
    forecast = [[x + vx * (t + 1), y + vy * (t + 1), yaw + 0.05 * t] for t in range(N_FUTURE)]
    a = {"id": f"a{rng.randrange(10**6)}", "length": length, "width": width, "forecast": forecast}
    if cls is not None:
        a["class"] = cls
    return a


def trajectory(rng, spread):
    x0, y0 = rng.gauss(0.0, spread), rng.gauss(8.0, spread)
    vx, vy = rng.gauss(0.0, 1.0), rng.gauss(2.0, 2.0)
    return [[x0 + vx * t, y0 + vy * t] for t in range(N_FUTURE)]


def random_case(rng, i):
    spread = rng.choice([3.0, 15.0, 45.0])  # the last puts many points off the grid
    plan = trajectory(rng, spread)
    truth = trajectory(rng, spread) if rng.random() < 0.5 else [[p[0] + rng.gauss(0, 1), p[1] + rng.gauss(0, 1)] for p in plan]
    agents = []
    for _ in range(rng.randint(1, 7)):
        near = rng.choice(plan + truth + [[rng.uniform(-70, 70), rng.uniform(-70, 70)]])
        cls = rng.choice([None, "car", "van", "truck", "bicycle", "pedestrian", "traffic_cone"])
        agents.append(agent(rng, near, cls))
    return {"id": f"r{i}", "plan": plan, "truth": truth, "agents": agents}


def write_file(path, cases, uniad_footprint):
    config = {}
    if uniad_footprint is not None:
        config["uniad_footprint"] = uniad_footprint
    with open(path, "w") as f:
        json.dump({"config": config, "trajectories": cases}, f)


def cmd_random(args):
    os.makedirs(args.out, exist_ok=True)
    rng = random.Random(args.seed)
    fps = footprints()
    per = -(-args.cases // len(fps))
    for name, fp in fps:
        cases = [random_case(rng, i) for i in range(per)]
        path = os.path.join(args.out, f"random-{name}.json")
        write_file(path, cases, fp)
        print(path)


def sweep_cases():
    """Waypoints on the cells' edges and centres, on and past the grid's border (both the
    point rule's edges at 0.25 + 0.5 k and the box rule's at 0.5 k), and axis-aligned boxes
    whose corners round from exact halves (ties to even)."""
    cases = []
    coords = [k * 0.25 for k in range(-212, 213)]  # -53 .. 53 m in quarter metres
    i = 0
    for lane in [-0.25, 0.0, 0.25, 0.5, 1.75]:
        for start in range(0, len(coords) - N_FUTURE, 3):
            ys = coords[start : start + N_FUTURE]
            plan = [[lane, y] for y in ys]
            truth = [[-lane - 2.0, y] for y in ys]
            # A box straddling the plan: yaw 0, centre and half sizes on quarter metres, so
            # its corners sit exactly on the rounding ties of occflow_label's np.round.
            cy = ys[2] + 0.25
            agents = [
                {"id": "tie", "class": "car", "length": 2.0, "width": 1.0,
                 "forecast": [[lane + 1.25, cy, 0.0]] * N_FUTURE},
                {"id": "edge", "length": 1.5, "width": 0.5,
                 "forecast": [[lane - 1.0, cy + 2.0, 0.0]] * N_FUTURE},
            ]
            cases.append({"id": f"s{i}", "plan": plan, "truth": truth, "agents": agents})
            cases.append({"id": f"t{i}", "plan": [[y, lane] for y in ys],
                          "truth": [[y, -lane - 2.0] for y in ys],
                          "agents": [{"id": "tie", "length": 1.0, "width": 3.0,
                                      "forecast": [[cy, lane + 0.75, 0.0]] * N_FUTURE}]})
            i += 1
    return cases


def cmd_sweep(args):
    os.makedirs(args.out, exist_ok=True)
    cases = sweep_cases()
    for name, fp in footprints():
        path = os.path.join(args.out, f"sweep-{name}.json")
        write_file(path, cases, fp)
        print(path)


# ---------------------------------------------------------------- checks


def load_inputs(path):
    with open(path) as f:
        return json.load(f)


def cmd_check_analyze(args):
    splits = load_inputs(args.inputs)
    with open(args.analyze) as f:
        report = json.load(f)
    ours = [t["uniad"] for t in report["trajectories"] if t.get("uniad") is not None]
    bad = 0
    steps = 0
    for s in splits:
        rc = ego_cells(s["ego_box"])
        row = s["rows"][0]
        assert len(s["frames"]) == len(ours) == len(row["plans"]), "frame counts differ"
        flags = []
        for frame, plan, got in zip(s["frames"], row["plans"], ours):
            seg = occupancy(frame["agents"])
            point, boxed, excluded = coll_flags(plan, frame["truth"], seg, rc)
            flags.append((point, boxed))
            steps += N_FUTURE
            for name, want in (("point", point), ("boxed", boxed), ("excluded", excluded)):
                if list(map(bool, want)) != got[name]:
                    bad += 1
                    if bad <= 10:
                        print(f"{frame['id']}: {name} ours {got[name]} reference {list(map(bool, want))}", file=sys.stderr)
        for k, name in ((0, "uniad_point"), (1, "uniad_box")):
            want = rates([f[k] for f in flags], row["averaging"])
            if not same(want, row[name]):
                bad += 1
                print(f"{name}: ours {row[name]} reference {want}", file=sys.stderr)
    collided = sum(sum(int(v) for v in t["boxed"]) for t in ours)
    print(f"{args.inputs}: {len(ours)} cases, {steps} steps, {collided} box collisions, {bad} differences")
    return 1 if bad else 0


def cmd_check_rows(args):
    splits = load_inputs(args.inputs)
    bad = 0
    for s in splits:
        rc = ego_cells(s["ego_box"])
        segs = [occupancy(f["agents"]) for f in s["frames"]]
        for row in s["rows"]:
            flags = [coll_flags(p, f["truth"], seg, rc) for p, f, seg in zip(row["plans"], s["frames"], segs)]
            for k, name in ((0, "uniad_point"), (1, "uniad_box")):
                want = rates([f[k] for f in flags], row["averaging"])
                ok = same(want, row[name])
                bad += not ok
                print(f"{s['split']:<4} {row['method']:<40} {row['context']:<5} {name:<12} ours {row[name]} reference {want} {'ok' if ok else 'DIFFERENT'}")
    return 1 if bad else 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("random")
    r.add_argument("out")
    r.add_argument("--cases", type=int, default=5000)
    r.add_argument("--seed", type=int, default=17)
    s = sub.add_parser("sweep")
    s.add_argument("out")
    a = sub.add_parser("check-analyze")
    a.add_argument("inputs")
    a.add_argument("analyze")
    w = sub.add_parser("check-rows")
    w.add_argument("inputs")
    args = p.parse_args()
    if args.cmd == "random":
        cmd_random(args)
        return 0
    if args.cmd == "sweep":
        cmd_sweep(args)
        return 0
    if args.cmd == "check-analyze":
        return cmd_check_analyze(args)
    return cmd_check_rows(args)


if __name__ == "__main__":
    sys.exit(main())
