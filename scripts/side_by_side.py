"""What scripts/compare_truth.py and compare_experiments.py share: two
outputs of one command, loaded by the caller's `load` into rows keyed
alike, and the keys both have, in BEFORE's order."""
import sys


def paired(load, command):
    """(before, after, keys) from argv's BEFORE and AFTER; exits with the
    caller's docstring on bad arguments, and names `command` when the two
    outputs share no row."""
    if len(sys.argv) != 3:
        sys.exit(sys.modules["__main__"].__doc__)
    before, after = load(sys.argv[1]), load(sys.argv[2])
    keys = [k for k in before if k in after]
    if not keys:
        sys.exit(f"no row in common: not the same {command} command")
    return before, after, keys
