"""Q_geo weights side by side on the kept sessions of a validation generation run: top-1 held.

    .venv/bin/python benchmarks/bench_open_vocab_generation.py --split val --store STORE ...
    .venv/bin/python benchmarks/rescore_qgeo.py STORE WEIGHTS [WEIGHTS ...] [--key qgeo_val]

Every session's K candidates were judged in MuJoCo once; each Q_geo re-ranks the kept ones
(bench_open_vocab_generation.top1_by: assess's own call) and its top-1 either held or not.
Suites as that bench's (seen / unseen by objects/splits.py). Choose on the seen rows only: the
held-out categories never choose anything. Writes KEY of benchmarks/results/open_vocab.json.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_observations import judged_candidates  # noqa: E402
from bench_open_vocab_generation import top1_by  # noqa: E402
from common import RESULTS, command_line, machine_info, merge_json  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("store")
    ap.add_argument("weights", nargs="+", help="Q_geo weights (the shipped ones: ovgrasp_studio/assets/models/qgeo.safetensors)")
    ap.add_argument("--key", default="qgeo_val")
    args = ap.parse_args()

    from ovgrasp_studio.generation.checkpoint import load_qgeo
    from ovgrasp_studio.objects.splits import is_heldout
    from ovgrasp_studio.session.store import SessionStore

    models = {w: load_qgeo(w) for w in args.weights}
    rows = []
    for summary in sorted(SessionStore(args.store).list(), key=lambda s: s.object or ""):
        if summary.status != "complete":
            continue
        _, held, kept, _ = judged_candidates(args.store, summary.id)
        category = summary.object.split("/")[0]
        rows.append({"object": summary.object, "suite": "unseen" if is_heldout(category) else "seen",
                     "top1_held_by": top1_by(models, args.store, summary.id, held, kept)})
        print(summary.object, " ".join("held" if v else "failed" for v in rows[-1]["top1_held_by"].values()), flush=True)
    result = {"store": args.store, "weights": args.weights, "rows": rows, "command": command_line(),
              "machine": machine_info()}
    for suite in ("seen", "unseen"):
        picked = [r for r in rows if r["suite"] == suite]
        result[suite] = {"n": len(picked), "top1": {w: round(float(np.mean([r["top1_held_by"][w] for r in picked])), 4)
                                                    for w in args.weights} if picked else {}}
        print(suite, result[suite])
    merge_json(RESULTS / "open_vocab.json", {args.key: result})


if __name__ == "__main__":
    main()
