#!/usr/bin/env bash
# Requests in millilitres against the scale, with and without the glass
# measured first: for each seed (its world drawn with --perturb SEED), the
# glass is measured (`pour calibrate-glass`), then each request is poured
# once through it and once through the catalogue's curve (--no-glass).
# Prints a Markdown table: ml asked, ml the scale weighed, per request and
# seed, and the error's mean and worst for each way.
#
#   scripts/words_volume.sh [FIRST_SEED] [COUNT] [CAMERA] [CONTAINER]
#   (default: 1100 5 1 cup; evaluation seeds are 1000 and up)
set -euo pipefail
cd "$(dirname "$0")/.."
first=${1:-1100}
count=${2:-5}
camera=${3:-1}
container=${4:-cup}
pour=target/release/pour
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
requests=("200 ml of sprite" "100 ml of water" "250 ml of coke")
for ((seed = first; seed < first + count; seed++)); do
    world=(--seed "$seed" --perturb "$seed" --camera "$camera" --no-run-folder --no-calibration
        --instance "words-volume-$$")
    glass="$work/glass-$seed.toml"
    if ! "$pour" calibrate-glass --container "$container" "${world[@]}" --out "$glass" \
        --json >"$work/glass-$seed.json" 2>/dev/null; then
        echo "seed $seed: the glass could not be measured" >&2
        continue
    fi
    for request in "${requests[@]}"; do
        text="$request in the $container"
        "$pour" "$text" "${world[@]}" --glass "$glass" --json 2>/dev/null |
            sed "s/^/glass\t$seed\t/" >>"$work/runs.tsv" || true
        "$pour" "$text" "${world[@]}" --no-glass --json 2>/dev/null |
            sed "s/^/catalogue\t$seed\t/" >>"$work/runs.tsv" || true
    done
done
python3 - "$work/runs.tsv" <<'EOF'
import json, re, sys
rows = []
for line in open(sys.argv[1]):
    way, seed, obj = line.rstrip("\n").split("\t", 2)
    s = json.loads(obj)
    asked = float(re.match(r"\s*([\d.]+)\s*ml", s.get("request_text", "")).group(1))
    rows.append((way, int(seed), s.get("request_text"), asked, s.get("volume_ml_scale"), s.get("outcome")))
print("| request | seed | through | outcome | asked ml | scale ml | error ml |")
print("|---|---|---|---|---|---|---|")
for way, seed, text, asked, scale, outcome in sorted(rows, key=lambda r: (r[2], r[1], r[0])):
    err = "-" if scale is None else f"{scale - asked:+.1f}"
    print(f"| {text} | {seed} | {way} | {outcome} | {asked:.0f} | {scale if scale is not None else '-'} | {err} |")
print()
for way in ("glass", "catalogue"):
    errs = [r[4] - r[3] for r in rows if r[0] == way and r[4] is not None and r[5] == "done"]
    if errs:
        mean = sum(errs) / len(errs)
        worst = max(errs, key=abs)
        print(f"through the {'measured glass' if way == 'glass' else 'catalogue curve'}: "
              f"{len(errs)} pours done, error mean {mean:+.1f} ml, worst {worst:+.1f} ml")
EOF
