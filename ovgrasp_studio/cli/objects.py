"""`ovgrasp-studio objects list | show`: the object library."""

from __future__ import annotations

from pathlib import Path

from ovgrasp_studio.cli.common import add_command, emit
from ovgrasp_studio.objects.splits import INSTANCE_SPLITS, is_heldout


def cmd_list(args) -> None:
    from ovgrasp_studio.objects.library import list_objects

    infos = list_objects(category=args.category, split=args.split)
    payload = {"objects": [
        {"name": i.name, "category": i.category, "parts": list(i.parts), "split": i.split, "source": i.source,
         "heldout_category": is_heldout(i.category)}
        for i in infos
    ]}
    by_cat: dict[str, list] = {}
    for i in infos:
        by_cat.setdefault(i.category, []).append(i)
    lines = [f"{len(infos)} objects in {len(by_cat)} categories"]
    for cat, items in sorted(by_cat.items()):
        splits = {s: sum(1 for i in items if i.split == s) for s in sorted({i.split for i in items})}
        split_text = ", ".join(f"{n} {s}" for s, n in splits.items())
        zero_shot = "  (held out: zero-shot)" if is_heldout(cat) else ""
        lines.append(f"  {cat:<12} parts: {', '.join(items[0].parts):<28} {split_text}   e.g. {items[0].name}{zero_shot}")
    emit(args, payload, "\n".join(lines))


def cmd_show(args) -> None:
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.objects.render import save_parts_png

    obj = load_object(args.name)
    out = Path(args.output or f"{obj.name.replace('/', '_')}.png")
    save_parts_png(obj, out)
    extent = (obj.mesh.bounds[1] - obj.mesh.bounds[0]).round(4).tolist()
    payload = {"name": obj.name, "category": obj.category, "parts": list(obj.part_names), "split": obj.split,
               "extent_m": extent, "mass_kg": obj.mass, "faces": len(obj.mesh.faces), "image": str(out.resolve())}
    emit(args, payload, f"{obj.name}: parts {', '.join(obj.part_names)}, extent {extent} m, "
                        f"mass {obj.mass:.3f} kg -> {out}")


def register(sub) -> None:
    objects = sub.add_parser("objects", help="the object library").add_subparsers(dest="objects_cmd", required=True)
    p = add_command(objects, "list", cmd_list, "list objects with their parts and split")
    p.add_argument("--category")
    p.add_argument("--split", choices=[*INSTANCE_SPLITS, "packaged"])
    p = add_command(objects, "show", cmd_show, "render an object with each part in its own colour")
    p.add_argument("name", help="e.g. mug/003 or packaged/pybullet_mug")
    p.add_argument("-o", "--output", help="PNG path (default NAME.png)")
