#!/usr/bin/env python3
"""Perception against render truth from two builds, side by side: before -> after.

    python3 scripts/compare_truth.py BEFORE AFTER

BEFORE and AFTER are the output of the same `perception_truth` command
(tests/examples/perception_truth.rs) run from two builds. Its table rows
(container, camera, drink, ...) are matched by their first three columns;
the per-level rows of `--by-level` and the failure lines are skipped.
Prints one Markdown table: liquid |error| p50 / p95 / max, foam top p95,
invalid frames and the mean signed error without foam, each as
`before -> after`, % of the container's height.
"""
from side_by_side import paired

# Columns of perception_truth's table, counted from 0 after the leading |.
COLUMNS = {
    "liquid p50 %": 5,
    "liquid p95 %": 6,
    "liquid max %": 7,
    "foam p95 %": 8,
    "invalid": 12,
    "bias without foam %": 14,
}


def load(path):
    rows = {}
    for line in open(path):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        # A table row has 16 cells; a --by-level row has 8.
        if len(cells) != 16 or cells[0] in ("container", "---"):
            continue
        rows[tuple(cells[:3])] = cells
    return rows


def main():
    before, after, keys = paired(load, "perception_truth")
    print("| container | camera | drink | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for key in keys:
        pairs = [f"{before[key][i]} → {after[key][i]}" for i in COLUMNS.values()]
        print("| " + " | ".join(key) + " | " + " | ".join(pairs) + " |")


if __name__ == "__main__":
    main()
