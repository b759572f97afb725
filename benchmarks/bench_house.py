"""The house in numbers: the layer contract, config fields without a flag, repeated code.

    .venv/bin/python benchmarks/bench_house.py [--before 14989d5]

- ``import_contract_ok``: import-linter's contracts (pyproject.toml, mirroring
  docs/architecture.md) all kept.
- ``cli_fields_unreachable``: fields of PipelineParams, RankingParams, BenchConfig (its pipeline
  included) and TrainConfig that no flag of their verb sets (cli/flags.unreachable).
- ``repeated_code_pairs``: pairs of places in ovgrasp_studio/ sharing six or more lines, by the
  workplace's ``duplicates`` tool, now and at ``--before`` (a temporary git worktree); null
  where the tool is not installed.

Writes benchmarks/results/house.json.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def contract_ok() -> tuple[bool, str]:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or "lint-imports"
    out = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True)
    summary = re.search(r"Contracts: \d+ kept, \d+ broken\.", out.stdout)
    return out.returncode == 0, summary.group(0) if summary else out.stdout[-500:]


def unreachable_fields() -> dict[str, list[str]]:
    import argparse as ap

    from ovgrasp_studio.bench.suite import BenchConfig
    from ovgrasp_studio.cli import build_parser
    from ovgrasp_studio.cli.flags import unreachable
    from ovgrasp_studio.generation.train_config import TrainConfig
    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.ranking import RankingParams

    def sub(*path):
        parser = build_parser()
        for name in path:
            parser = next(a for a in parser._actions if isinstance(a, ap._SubParsersAction)).choices[name]
        return parser

    configs = {"run": (PipelineParams, ("run",)), "rerank": (RankingParams, ("rerank",)),
               "bench run": (BenchConfig, ("bench", "run")), "train": (TrainConfig, ("train",))}
    return {verb: unreachable(cls, sub(*path)) for verb, (cls, path) in configs.items()}


def duplicate_pairs(tree: Path) -> int | None:
    if shutil.which("duplicates") is None:
        return None
    out = subprocess.run(["duplicates", "--most", "1"], cwd=tree / "ovgrasp_studio", capture_output=True,
                         text=True).stdout
    first = out.splitlines()[0] if out else ""
    if first.startswith("no duplicates"):
        return 0
    found = re.match(r"(\d+) pairs? of places", first)
    return int(found.group(1)) if found else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default="14989d5", help="the commit to count repeated code at, for the 'before'")
    args = ap.parse_args()
    ok, summary = contract_ok()
    missing = unreachable_fields()
    with tempfile.TemporaryDirectory(prefix="ovgrasp-house-") as tmp:
        before_tree = Path(tmp) / "before"
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(before_tree), args.before], cwd=ROOT,
                       check=True)
        try:
            before = duplicate_pairs(before_tree)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(before_tree)], cwd=ROOT, check=False)
    results = {"import_contract_ok": ok, "import_contract": summary,
               "cli_fields_unreachable": sum(len(v) for v in missing.values()), "cli_unreachable_by_verb": missing,
               "repeated_code_pairs": {"before": before, "after": duplicate_pairs(ROOT), "before_commit": args.before},
               "command": command_line(), "machine": machine_info()}
    write_json(RESULTS / "house.json", results)
    print(results)


if __name__ == "__main__":
    main()
