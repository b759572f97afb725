"""`ovgrasp-studio parse "TEXT"`: what the instruction parser reads in a text, and which words
matched the vocabulary and which passed through verbatim to the scorer."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, emit


def cmd_parse(args) -> None:
    from ovgrasp_studio.escape import for_terminal
    from ovgrasp_studio.grounding.instruction import make_parser, part_prompt

    target = make_parser(args.parser).parse(args.text)
    payload = target.to_dict() | {"prompt": part_prompt(target)}
    known = lambda flag: "vocabulary" if flag else "passed through"  # noqa: E731
    lines = [f"object     {target.object!r} ({known(target.object_known)})",
             "part       " + (f"{target.part!r} ({known(target.part_known)})" if target.part else "none (the whole object)"),
             f"relation   {for_terminal(target.relation or 'none')}"]
    if target.reference:
        lines.append(f"reference  {target.reference!r} (named beside the target, not grasped)")
    if target.passed_through:
        lines.append(f"modifiers  {for_terminal(', '.join(target.passed_through))} "
                     "(kept in the instruction, not in the names)")
    lines.append(f"prompt     {payload['prompt']!r}")
    emit(args, payload, "\n".join(lines))


def register(sub) -> None:
    p = add_command(sub, "parse", cmd_parse, "show how an instruction is read (object, part, relation)")
    p.add_argument("text", help='e.g. "lift the kettle using its handle"')
    p.add_argument("--parser", default="rules", help="a registered parser (default rules)")
