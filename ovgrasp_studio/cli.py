"""The `ovgrasp-studio` command: a thin layer over the Python API.

Every command that prints results takes --json (one JSON document on stdout). Errors caused
by input or setup print `error:` and `hint:` lines on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ovgrasp_studio.errors import OvgraspError


def _emit(args, payload: dict, text: str) -> None:
    print(json.dumps(payload, indent=2) if args.json else text)


# --- objects -----------------------------------------------------------------------------
def cmd_objects_list(args) -> None:
    from ovgrasp_studio.objects.library import list_objects

    infos = list_objects(category=args.category, split=args.split)
    payload = {"objects": [
        {"name": i.name, "category": i.category, "parts": list(i.parts), "split": i.split, "source": i.source}
        for i in infos
    ]}
    by_cat: dict[str, list] = {}
    for i in infos:
        by_cat.setdefault(i.category, []).append(i)
    lines = [f"{len(infos)} objects in {len(by_cat)} categories"]
    for cat, items in sorted(by_cat.items()):
        splits = {s: sum(1 for i in items if i.split == s) for s in sorted({i.split for i in items})}
        split_text = ", ".join(f"{n} {s}" for s, n in splits.items())
        lines.append(f"  {cat:<10} parts: {', '.join(items[0].parts):<24} {split_text}   e.g. {items[0].name}")
    _emit(args, payload, "\n".join(lines))


def cmd_objects_show(args) -> None:
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.objects.render import save_parts_png

    obj = load_object(args.name)
    out = Path(args.output or f"{obj.name.replace('/', '_')}.png")
    save_parts_png(obj, out)
    extent = (obj.mesh.bounds[1] - obj.mesh.bounds[0]).round(4).tolist()
    payload = {"name": obj.name, "category": obj.category, "parts": list(obj.part_names), "split": obj.split,
               "extent_m": extent, "mass_kg": obj.mass, "faces": len(obj.mesh.faces), "image": str(out.resolve())}
    _emit(args, payload, f"{obj.name}: parts {', '.join(obj.part_names)}, extent {extent} m, "
                         f"mass {obj.mass:.3f} kg -> {out}")


# --- observe / sessions ------------------------------------------------------------------
def cmd_observe(args) -> None:
    from ovgrasp_studio.pipeline.observe import observe_into_session

    result = observe_into_session(args.object, seed=args.seed, n_points=args.points, store_root=args.store)
    _emit(args, result, "\n".join(f"{k}: {v}" for k, v in result.items() if not isinstance(v, (dict, list))))


def cmd_sessions_list(args) -> None:
    from ovgrasp_studio.session import SessionStore

    rows = SessionStore(args.store).list()
    payload = {"sessions": [r.__dict__ for r in rows]}
    text = "\n".join(f"{r.id}  {r.kind:<12} {r.status:<11} {r.object or ''}  {r.instruction or ''}" for r in rows)
    _emit(args, payload, text or "no sessions yet")


def cmd_demo(args) -> None:
    from ovgrasp_studio.pipeline.demo import run_demo

    result = run_demo(store_root=args.store)
    _emit(args, result, result.pop("_text", ""))


# --- parser -----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ovgrasp-studio", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def command(name, func, help, parent=sub):
        p = parent.add_parser(name, help=help, description=help)
        p.add_argument("--json", action="store_true", help="print one JSON document")
        p.set_defaults(func=func)
        return p

    objects = sub.add_parser("objects", help="the object library").add_subparsers(dest="objects_cmd", required=True)
    p = command("list", cmd_objects_list, "list objects with their parts and split", objects)
    p.add_argument("--category")
    p.add_argument("--split", choices=["train", "test", "packaged"])
    p = command("show", cmd_objects_show, "render an object with each part in its own colour", objects)
    p.add_argument("name", help="e.g. mug/003 or packaged/pybullet_mug")
    p.add_argument("-o", "--output", help="PNG path (default NAME.png)")

    p = command("observe", cmd_observe, "render a table-top RGB-D observation into a new session")
    p.add_argument("--object", required=True, help="library object, e.g. mug/003")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--points", type=int, default=4096, help="points in the downsampled cloud")
    p.add_argument("--store", help="session store folder (default ./sessions or $OVGRASP_SESSIONS)")

    sessions = sub.add_parser("sessions", help="the session store").add_subparsers(dest="sessions_cmd", required=True)
    p = command("list", cmd_sessions_list, "list sessions", sessions)
    p.add_argument("--store")

    p = command("demo", cmd_demo, "run the default object and instruction end to end")
    p.add_argument("--store")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except OvgraspError as exc:
        print(f"error: {exc.message}", file=sys.stderr)
        if exc.hint:
            print(f"hint: {exc.hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; finished stages are kept (`run --resume` continues)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
