#!/usr/bin/env python3
"""Several builds' runs of the same pours, row by row.

    python3 scripts/pour_rows.py NAME=FILE [NAME=FILE ...]

Each FILE is the output of the same `pour bench pours ... --each` command
(or several, concatenated) from one build; NAME labels its column. The
JSON lines starting `{` are read and grouped by container, camera, drink
and target. Each cell is the mean signed final - target by the scale,
the mean |final - target| and the worst, % of the height, over the pours
that ended `done` (the others are counted after the figures). The last
row gives every build's mean and worst over all its pours, and how many
were within 0.5 % of their target.
"""
import statistics
import sys

from compare_pours import load


def main(args):
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    builds = [a.split("=", 1) for a in args]
    rows, order = {}, []
    for name, path in builds:
        for r in load(path):
            key = (r["container"], r.get("camera", "?"), r["drink"], round(r["target_pct"]))
            if key not in rows:
                rows[key] = {}
                order.append(key)
            error = r["final_level_pct_scale"] - r["target_pct"] if r["outcome"] == "done" else None
            rows[key].setdefault(name, []).append(error)
    names = [n for n, _ in builds]
    print("| container | camera | drink | target | " + " | ".join(names) + " |")
    print("|---|---|---|---|" + "---|" * len(names))
    every = {n: [] for n in names}
    for key in order:
        cells = []
        for n in names:
            runs = rows[key].get(n, [])
            done = [e for e in runs if e is not None]
            every[n] += done
            if not done:
                cells.append(f"none done of {len(runs)}")
                continue
            cell = "{:+.2f} / {:.2f} / {:.2f}".format(
                statistics.mean(done),
                statistics.mean(abs(e) for e in done),
                max(abs(e) for e in done),
            )
            if len(done) < len(runs):
                cell += f" ({len(runs) - len(done)} not done)"
            cells.append(cell)
        print("| " + " | ".join(map(str, key)) + " | " + " | ".join(cells) + " |")
    totals = []
    for n in names:
        done = every[n]
        if not done:
            totals.append("none done")
            continue
        within = sum(abs(e) <= 0.5 for e in done)
        totals.append(
            "{:.2f} / {:.2f} ({} of {} within 0.5 %)".format(
                statistics.mean(abs(e) for e in done), max(abs(e) for e in done), within, len(done)
            )
        )
    print("| all | | | | " + " | ".join(totals) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
