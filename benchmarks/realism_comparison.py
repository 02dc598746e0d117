"""docs/realism.md's comparison: policies trained under "off", under "sitl" and with domain
randomisation, each flown under every realism preset, over several seeds, with Wilson intervals.

    python benchmarks/realism_comparison.py off=runs/sac_off_s0,runs/sac_off_s1,runs/sac_off_s2 \\
        sitl=runs/sac_sitl_s0,... robust=runs/sac_robust_s0,... [--episodes 200] [--seed 1] \\
        [--presets off,sitl,field] [--out FILE.json]

Every cell is what ``uavland eval DIR --episodes N --seed S --realism PRESET`` measures
(``agents.evaluate.evaluate_run``): the same fresh starts (seed 1; training evaluated on
seed 0) and, per preset, the same draws of estimate errors, wind and vehicles for every policy.
Per group and preset: each seed's last policy (``policy.npz``) and best-evaluated one, and the
pooled rates over seeds x starts with their 95 % Wilson interval (the interval of the pooled
episodes; the spread between seeds is in the per-seed columns). The PD baseline flies the same
episodes (one row per preset).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from uavland.agents.evaluate import evaluate_run
from uavland.evaluation import wilson_interval


def pooled(rows: list[dict], measure: str) -> dict:
    n = sum(r["episodes"] for r in rows)
    k = sum(round(r[measure] * r["episodes"]) for r in rows)
    return {"rate": k / n, "ci": wilson_interval(k, n), "per_seed": [r[measure] for r in rows], "n": n}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("groups", nargs="+", help="LABEL=DIR,DIR,... (one run folder per seed)")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--presets", default="off,sitl,field")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    groups = {}
    for item in args.groups:
        label, _, dirs = item.partition("=")
        groups[label] = [Path(d) for d in dirs.split(",")]
    rows = []
    for preset in args.presets.split(","):
        pd = None
        for label, dirs in groups.items():
            began = time.perf_counter()
            results = [evaluate_run(d, args.episodes, args.seed, realism=preset) for d in dirs]
            algo = next(name for name in results[0] if name.endswith("(best)")).removesuffix(" (best)")
            for which, name in (("last", algo), ("best", f"{algo} (best)")):
                per_seed = [r[name] for r in results]
                row = {
                    "trained": label, "policy": which, "flown under": preset,
                    "success": pooled(per_seed, "success_rate"),
                    "red_zone": pooled(per_seed, "red_zone_rate"),
                    "touchdown_rate": sum(r["touchdown_rate"] for r in per_seed) / len(per_seed),
                    "touchdown_speed": sum(r["touchdown_speed"] for r in per_seed) / len(per_seed),
                    "runs": [str(d) for d in dirs], "seconds": time.perf_counter() - began,
                }  # fmt: skip
                rows.append(row)
                print(json.dumps(row), flush=True)
            for r in results:  # the baseline flies the same episodes in every call
                pd = pd or r["pd"]
                assert r["pd"] == pd, "PD's episodes differ between calls: the draws are not fixed"
        row = {
            "trained": "PD baseline", "policy": "pd", "flown under": preset,
            "success": pooled([pd], "success_rate"), "red_zone": pooled([pd], "red_zone_rate"),
            "touchdown_rate": pd["touchdown_rate"], "touchdown_speed": pd["touchdown_speed"],
        }  # fmt: skip
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
