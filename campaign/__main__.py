"""Command line of the reliability campaign.

    python3 -m campaign run --cases 400 --seed 1 --out campaign/results [--jobs 2] [--timeout 60]
    python3 -m campaign one SEED        # rerun one case alone (capped child), print its record
    python3 -m campaign one SEED --timeout 600   # with a longer CPU limit
    python3 -m campaign show SEED       # print the case's description only
    python3 -m campaign child SEED      # internal: run in this process, print one JSON line

``run`` runs seeds ``SEED .. SEED + CASES - 1`` and writes ``OUT/campaign.jsonl`` (every
case's record, seed included), ``OUT/table.md`` and ``OUT/failures.json`` (the smallest seed
of each failure kind).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m campaign", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a campaign")
    r.add_argument("--cases", type=int, default=400)
    r.add_argument("--seed", type=int, default=1, help="first case seed")
    r.add_argument("--out", default="campaign/results")
    r.add_argument("--jobs", type=int, default=2, help="concurrent case processes (at most 2 here)")
    r.add_argument("--determinism", type=int, default=6, help="meshed cases rerun to compare bit for bit")
    parsers = {name: sub.add_parser(name) for name in ("one", "show", "child")}
    for p in parsers.values():
        p.add_argument("seed", type=int)
    # the hang guard, in CPU seconds (a child that waits is stopped after five times as many
    # wall seconds): the verdicts do not depend on what else the machine runs
    for p in (r, parsers["one"]):
        p.add_argument("--timeout", type=float, default=None, help="CPU seconds before a case is stopped (60)")
    args = ap.parse_args(argv)

    from . import run as runner
    if args.cmd == "child":
        print(json.dumps(runner.execute(args.seed), default=float), flush=True)
        return 0
    if args.cmd == "show":
        from .cases import draw
        print(json.dumps(draw(args.seed).describe(), indent=1, default=float))
        return 0
    if args.cmd == "one":
        rec = runner.run_isolated(args.seed, args.timeout or runner.TIMEOUT_S)
        print(json.dumps(rec, indent=1, default=float))
        return 0 if rec["outcome"] in ("meshed", "expected_error") else 1
    os.makedirs(args.out, exist_ok=True)
    t0 = time.time()
    seeds = range(args.seed, args.seed + args.cases)
    results = runner.run_many(seeds, jobs=args.jobs, out_jsonl=os.path.join(args.out, "campaign.jsonl"),
                               timeout=args.timeout or runner.TIMEOUT_S)
    det = runner.check_determinism(results, args.determinism) if args.determinism else None
    text = runner.table(results, det)
    text += f"\n{len(results)} cases (seeds {args.seed}..{args.seed + args.cases - 1}) in {time.time() - t0:.0f} s.\n"
    with open(os.path.join(args.out, "table.md"), "w") as fh:
        fh.write(text)
    with open(os.path.join(args.out, "failures.json"), "w") as fh:
        json.dump({"smallest_seeds": runner.smallest_seeds(results), "determinism": det}, fh, indent=1)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
