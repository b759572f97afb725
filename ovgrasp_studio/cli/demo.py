"""`ovgrasp-studio demo` (what `make demo` runs): the default object and instruction end to end."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, add_process_times, add_store, emit
from ovgrasp_studio.cli.result_text import format_result


def cmd_demo(args) -> None:
    from ovgrasp_studio.pipeline.demo import partial_text, run_demo
    from ovgrasp_studio.process_clock import age_ms
    from ovgrasp_studio.recording import record_result

    started_ms = age_ms()
    result = record_result(run_demo(store_root=args.store, progress=not args.json), store_root=args.store,
                           progress=not args.json)
    add_process_times(result, started_ms)
    missing = result.get("missing_weights")
    emit(args, result, partial_text(result, missing) if missing else format_result(result))


def register(sub) -> None:
    p = add_command(sub, "demo", cmd_demo, "run the default object and instruction end to end")
    add_store(p)
