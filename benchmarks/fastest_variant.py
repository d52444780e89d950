"""The fastest of the ``bench_mjx.py`` records in a folder, as shell exports for the GPU phases.

Reads every ``*.json`` there (``bench_mjx.py`` records of variants that change no result:
env settings given with ``--set``, XLA flags), takes each one's physics steps per second
at ``--bags``, and prints ``export XLA_FLAGS=... HRLJAX_SETS=...`` for the fastest. A
variant must beat ``default.json`` by ``--margin`` (5 %) to be chosen: a smaller
difference is within the spread of two timings of one program. Records measured with
``--physics-only`` do not run the environment and are left out.

    python benchmarks/fastest_variant.py /tmp/var --bags 2000 > /tmp/hrljax_best.sh
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys


def rate_at(record: dict, bags: int) -> float:
    return max((r["mjx"]["physics_steps_per_s"] for r in record["rows"] if r["bags"] == bags), default=0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder")
    ap.add_argument("--bags", type=int, default=2000)
    ap.add_argument("--margin", type=float, default=0.05)
    args = ap.parse_args()
    records = {}
    for path in sorted(glob.glob(os.path.join(args.folder, "*.json"))):
        try:
            with open(path) as f:
                rec = json.load(f)
        except (OSError, ValueError) as err:  # a variant cut short by its time limit
            print(f"# skipped {path}: {err}", file=sys.stderr)
            continue
        if not rec["meta"].get("physics_only"):
            records[os.path.basename(path)] = rec
    base = rate_at(records["default.json"], args.bags) if "default.json" in records else 0.0
    best, best_rate = None, base * (1.0 + args.margin)
    for name, rec in records.items():
        rate = rate_at(rec, args.bags)
        print(f"# {name}: {rate:.0f} physics steps/s at {args.bags} bags")
        if name != "default.json" and rate > best_rate:
            best, best_rate = name, rate
    if best is None:
        print(f"# none beats default.json by {args.margin:.0%}: the defaults")
        print("export XLA_FLAGS='' HRLJAX_SETS=''")
        return
    meta = records[best]["meta"]
    sets = " ".join(f"{k}={json.dumps(v)}" for k, v in meta["env_settings"].items())
    print(f"# fastest: {best}")
    print(f"export XLA_FLAGS='{meta['xla_flags']}' HRLJAX_SETS='{sets}'")


if __name__ == "__main__":
    main()
