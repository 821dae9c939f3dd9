#!/usr/bin/env python3
"""Prints measure_gear results against the synthetic generator's truth.

usage: compare_truth.py results.jsonl truth.json
"""
import json
import math
import os
import sys


def angle_deg(a, b):
    dot = sum(x * y for x, y in zip(a, b))
    na = math.sqrt(sum(x * x for x in a))
    nb = math.sqrt(sum(x * x for x in b))
    return math.degrees(math.acos(max(-1.0, min(1.0, dot / (na * nb)))))


def main(results_path, truth_path):
    with open(truth_path) as f:
        truth = {os.path.basename(fr["file"]): fr for fr in json.load(f)["frames"]}
    print(f"{'frame':<24}{'ok':>4}{'centre err mm':>15}{'normal err deg':>16}{'corners':>9}  note")
    failed = 0
    with open(results_path) as f:
        for line in f:
            r = json.loads(line)
            name = os.path.basename(r["frame"])
            t = truth.get(name)
            if not r["ok"] or t is None:
                failed += 1
                print(f"{name:<24}{'no':>4}  {r.get('error') or 'no truth for this frame'}")
                continue
            de = math.dist(r["center_mm"], t["center_mm"])
            dn = angle_deg(r["normal"], t["normal"])
            note = ""
            if r.get("ambiguous"):
                # Both normal candidates fit the ellipse equally well
                # (docs/algorithms.md#two-fold-ambiguity); say how
                # far the other one is rather than hide it.
                others = [angle_deg(n, t["normal"]) for n in r.get("normal_candidates", [])]
                note = "ambiguous normal; candidates off by " + ", ".join(f"{o:.3f}" for o in others) + " deg"
            print(f"{name:<24}{'yes':>4}{de:>15.4f}{dn:>16.4f}{r['corners_used']:>9}  {note}")
    return 1 if failed else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
