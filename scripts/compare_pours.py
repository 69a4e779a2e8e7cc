#!/usr/bin/env python3
"""Two populations of the same pours side by side: before -> after.

    python3 scripts/compare_pours.py BEFORE AFTER CAMERAS

BEFORE and AFTER are the output of the same `pour bench pours ... --each
--camera CAMERAS` run from two builds (the JSON lines starting `{` are
read; the Markdown table is skipped). A summary names its `camera`
(since session 13); an older one does not, and as the lines come
container, camera, drink, target, seed, in that order, the camera of its
line i is CAMERAS[i // (n / len(CAMERAS))]. Prints a Markdown
table per camera x drink (done, within 2 % of the target by the scale,
mean and worst |final - target|, spill, then the mean signed final -
target, the mean pour time and the most dribble), the totals (the same
figures as the table's, over all pours), and every pour whose error moved
by more than a point.
"""
import collections
import json
import statistics
import sys


def load(path):
    return [json.loads(line) for line in open(path) if line.startswith("{")]


def error(run):
    return abs(run["final_level_pct_scale"] - run["target_pct"])


def stats(runs):
    errors = [error(r) for r in runs]
    return (
        sum(r["outcome"] == "done" for r in runs),
        sum(e <= 2 for e in errors),
        statistics.mean(errors),
        max(errors),
        sum(r["spill_ml"] for r in runs),
        statistics.mean(r["final_level_pct_scale"] - r["target_pct"] for r in runs),
        statistics.mean(r["pour_time_s"] for r in runs),
        max(r["dribble_ml"] for r in runs),
    )


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    before, after = load(sys.argv[1]), load(sys.argv[2])
    cameras = sys.argv[3].split(",")
    if len(before) != len(after) or not before or len(before) % len(cameras):
        sys.exit(f"{len(before)} and {len(after)} pours for {len(cameras)} cameras: not the same run")
    per_camera = len(before) // len(cameras)

    def camera_of(i, run):
        return run.get("camera", cameras[i // per_camera])

    def groups(runs):
        g = collections.defaultdict(list)
        for i, r in enumerate(runs):
            g[(camera_of(i, r), r["drink"])].append(r)
        return g

    gb, ga = groups(before), groups(after)
    print("| camera | drink | pours | done old → new | within 2 % old → new | "
          "mean abs error % old → new | worst % old → new | spill ml (sum) old → new | "
          "mean signed error % old → new | mean pour time s old → new | "
          "most dribble ml old → new |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for key in sorted(gb):
        b, a = stats(gb[key]), stats(ga[key])
        print(f"| {key[0]} | {key[1]} | {len(gb[key])} | {b[0]} → {a[0]} | {b[1]} → {a[1]} | "
              f"{b[2]:.2f} → {a[2]:.2f} | {b[3]:.2f} → {a[3]:.2f} | {b[4]:.1f} → {a[4]:.1f} | "
              f"{b[5]:+.2f} → {a[5]:+.2f} | {b[6]:.1f} → {a[6]:.1f} | {b[7]:.1f} → {a[7]:.1f} |")
    for name, runs in (("old", before), ("new", after)):
        done, within, mean, worst, spill, _, _, dribble = stats(runs)
        outcomes = collections.Counter(r["outcome"] for r in runs)
        print(f"{name} {len(runs)} done {done} within2 {within} "
              f"mean {mean:.2f} worst {worst:.2f} outcomes {dict(outcomes)} "
              f"spill {spill:.1f} most dribble {dribble:.1f}")
    for i, (b, a) in enumerate(zip(before, after)):
        if abs(error(b) - error(a)) > 1:
            print(f"changed {camera_of(i, a)} {b['drink']} {b['seed']} "
                  f"{b['final_level_pct_scale']:.2f} -> {a['final_level_pct_scale']:.2f} "
                  f"{b['outcome']} -> {a['outcome']}")


if __name__ == "__main__":
    main()
