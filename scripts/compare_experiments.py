#!/usr/bin/env python3
"""Two `pour experiments` outputs side by side: before -> after.

    python3 scripts/compare_experiments.py BEFORE AFTER

BEFORE and AFTER are the Markdown output of the same `pour experiments`
command (same --trials and --first-seed) from two builds. The rows of
Tables I-IV are matched by drink, container, camera and target; the
predictor table is skipped. Prints one Markdown table: the mean final
level, |mean final - target|, sigma, the worst trial's error (% of the
height), trials done and the mean pour time (s), each `before -> after`,
then how many rows meet issue 12's level goal (|mean final - target| and
sigma at most 0.5 %), the most spill of any trial, the trials that
overflowed, and the rows whose mean pour time is over the paper's, each
before and after.
"""
from side_by_side import paired

GOAL_PCT = 0.5


def load(path):
    rows, header = {}, None
    for line in open(path):
        if not line.startswith("|"):
            header = None if not line.strip() else header
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == "drink" and "final" in cells:
            header = cells
            continue
        if header is None or cells[0].startswith("---") or len(cells) != len(header):
            continue
        row = dict(zip(header, cells))
        rows[(row["drink"], row["container"], row["camera"], row["target"])] = row
    return rows


def meets(row):
    return (abs(float(row["final"]) - float(row["target"])) <= GOAL_PCT
            and float(row["sigma"]) <= GOAL_PCT)


def main():
    before, after, keys = paired(load, "pour experiments")
    print("| drink | container | camera | target | final | abs(final - target) | sigma "
          "| worst error % | done | time s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key in keys:
        b, a = before[key], after[key]
        off = lambda r: f"{abs(float(r['final']) - float(r['target'])):.2f}"
        cells = [
            f"{b['final']} → {a['final']}",
            f"{off(b)} → {off(a)}",
            f"{b['sigma']} → {a['sigma']}",
            f"{b['worst error %']} → {a['worst error %']}",
            f"{b['done']} → {a['done']}",
            f"{b['time s']} → {a['time s']}",
        ]
        print("| " + " | ".join(key) + " | " + " | ".join(cells) + " |")
    def totals(rows):
        rows = [rows[k] for k in keys]
        return (
            sum(meets(r) for r in rows),
            max(float(r["spill ml (max)"]) for r in rows),
            sum(int(r["overflow"]) for r in rows),
            sum(float(r["time s"]) > float(r["paper time s"]) for r in rows),
        )

    b, a = totals(before), totals(after)
    print(f"\nrows meeting |final - target| <= {GOAL_PCT} % and sigma <= {GOAL_PCT} %: "
          f"{b[0]} → {a[0]} of {len(keys)}")
    print(f"most spill of a trial, ml: {b[1]:.1f} → {a[1]:.1f}; trials overflowed: "
          f"{b[2]} → {a[2]}; rows slower than the paper: {b[3]} → {a[3]}")


if __name__ == "__main__":
    main()
