"""`ovgrasp-studio run`: the pipeline on a library object, a mesh or a sensor cloud, into a new
session (or `--resume` one). Every PipelineParams field is a flag (cli/flags.py)."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, add_process_times, add_store, emit
from ovgrasp_studio.cli.flags import add_flags, given
from ovgrasp_studio.cli.result_text import format_result
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.pipeline.params import PipelineParams


def params_from(args) -> PipelineParams:
    return PipelineParams(**given(args, PipelineParams))


def _parts(specs: list[str]) -> dict[str, str]:
    from ovgrasp_studio.pipeline.source import check_part_name

    parts = {}
    for spec in specs or []:
        name, sep, path = spec.partition("=")
        if not sep or not name or not path:
            raise OvgraspError(f"--part {spec!r} is not NAME=FILE", hint="e.g. --part handle=handle.stl")
        if name in parts:
            raise OvgraspError(f"--part {name} is given twice ({parts[name]} and {path})",
                               hint="give each part once; a part made of several files: merge them into one mesh")
        parts[check_part_name(name)] = path
    return parts


def cmd_run(args) -> None:
    from ovgrasp_studio.pipeline.run import resume, run_pipeline
    from ovgrasp_studio.pipeline.source import Source
    from ovgrasp_studio.process_clock import age_ms
    from ovgrasp_studio.recording import record_result

    started_ms = age_ms()                       # the interpreter and the pipeline's modules are loaded
    if args.resume:
        result = resume(args.resume, store_root=args.store, progress=not args.json)
    else:
        chosen = [x for x in (args.object, args.scene, args.mesh, args.points) if x]
        if len(chosen) != 1:
            raise OvgraspError("give exactly one of --object, --scene, --mesh or --points",
                               hint="e.g. ovgrasp-studio run --object mug/003 --instruction 'grasp the mug by its handle'")
        if not args.instruction:
            raise OvgraspError("--instruction is required", hint="e.g. --instruction 'grasp the mug by its handle'")
        if args.scene:
            from ovgrasp_studio.pipeline.scene_spec import read_scene_spec

            source = Source.library(read_scene_spec(args.scene))   # a list of one is that one object
        elif args.object:
            source = Source.library(args.object)
        elif args.mesh:
            source = Source.mesh(args.mesh, _parts(args.part), scale=args.scale)
        else:
            source = Source.points(args.points)
        result = run_pipeline(source, args.instruction, params_from(args), store_root=args.store,
                              progress=not args.json)
    record_result(result, store_root=args.store, progress=not args.json)
    add_process_times(result, started_ms)
    emit(args, result, format_result(result))


def register(sub) -> None:
    p = add_command(sub, "run", cmd_run, "run the pipeline on an object, a mesh or a sensor cloud into a new session")
    src = p.add_argument_group("source (exactly one)")
    src.add_argument("--object", action="append",
                     help="library object, e.g. mug/003 (repeat for a scene of up to 4: --object mug/003 --object bowl/041)")
    src.add_argument("--scene", metavar="FILE", help='a scene spec: JSON {"objects": ["mug/003", "bowl/041"]}')
    src.add_argument("--mesh", help="your mesh (OBJ/STL/GLB/PLY), simulated in MuJoCo")
    src.add_argument("--part", action="append", metavar="NAME=FILE", help="a part mesh of --mesh (repeatable)")
    src.add_argument("--scale", type=float, default=1.0, help="scale of --mesh to metres (e.g. 0.001 for mm)")
    src.add_argument("--points", help="a sensor point cloud (PLY/NPZ): no simulation, no ground truth")
    p.add_argument("--instruction", help='e.g. "grasp the mug by its handle"')
    p.add_argument("--resume", metavar="SESSION", help="continue an interrupted session from its last finished stage")
    add_flags(p, PipelineParams)
    add_store(p)
