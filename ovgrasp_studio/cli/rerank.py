"""`ovgrasp-studio rerank SESSION`: new ranking parameters, no re-sampling, no re-simulation;
stored as a named variant. Every RankingParams field is a flag."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, add_store, emit
from ovgrasp_studio.cli.flags import add_flags, given
from ovgrasp_studio.cli.result_text import format_result
from ovgrasp_studio.ranking import RankingParams


def cmd_rerank(args) -> None:
    from ovgrasp_studio.escape import for_terminal
    from ovgrasp_studio.pipeline.run import rerank
    from ovgrasp_studio.recording import record_result

    result = rerank(args.session, variant=args.name, store_root=args.store, progress=not args.json,
                    **given(args, RankingParams))
    record_result(result, store_root=args.store, progress=False)
    rows = ["rank  idx  Score_final  Score_sem  Score_geo"] + [
        f"{r['rank']:>4} {r['idx']:>4}  {r['score_final']:>11.3f}  {r['score_sem']:>9.3f}  {r['score_geo']:>9.3f}"
        for r in result["ranking"] if r["rank"] is not None]
    text = (format_result(result) + f"\nvariant      {for_terminal(result['variant'])} "
            f"(re-ranked in {result['timings_ms']['rank']:.1f} ms)\n")
    emit(args, result, text + "\n".join(rows))


def register(sub) -> None:
    p = add_command(sub, "rerank", cmd_rerank,
                    "re-rank a session for new ranking parameters (no re-sampling, no re-simulation)")
    p.add_argument("session")
    add_flags(p, RankingParams, default_note="the session's own")
    p.add_argument("--name", help="variant name (default from the parameters)")
    add_store(p)

