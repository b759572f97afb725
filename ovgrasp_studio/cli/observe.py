"""`ovgrasp-studio observe`: only the RGB-D observation, into a new session."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, add_store, emit
from ovgrasp_studio.errors import OvgraspError


def cmd_observe(args) -> None:
    from ovgrasp_studio.pipeline.observe import observe_into_session

    if bool(args.object) == bool(args.scene):
        raise OvgraspError("give exactly one of --object or --scene",
                           hint="e.g. ovgrasp-studio observe --object mug/003, or --scene scene.json")
    if args.scene:
        from ovgrasp_studio.pipeline.scene_spec import read_scene_spec

        names = read_scene_spec(args.scene)
    else:
        names = args.object
    result = observe_into_session(names, seed=args.seed, n_points=args.points, store_root=args.store,
                                  progress=not args.json)
    from ovgrasp_studio.escape import for_terminal

    emit(args, result, "\n".join(f"{k}: {for_terminal(v)}" for k, v in result.items()
                                  if not isinstance(v, (dict, list))))


def register(sub) -> None:
    p = add_command(sub, "observe", cmd_observe, "render a table-top RGB-D observation into a new session")
    p.add_argument("--object", action="append",
                   help="library object, e.g. mug/003 (repeat for a scene of up to 4: --object mug/003 --object bowl/041)")
    p.add_argument("--scene", metavar="FILE", help='a scene spec: JSON {"objects": ["mug/003", "bowl/041"]}')
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--points", type=int, default=4096, help="points in the downsampled cloud")
    add_store(p)
