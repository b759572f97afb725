"""`ovgrasp-studio view SESSION`: the recording in Rerun's web viewer on 127.0.0.1."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_store


def cmd_view(args) -> None:
    from ovgrasp_studio.recording import serve_viewer

    serve_viewer(args.session, port=args.port, web_port=args.web_port, store_root=args.store)


def register(sub) -> None:
    p = sub.add_parser("view", help="serve a session's recording in Rerun's web viewer on 127.0.0.1")
    p.set_defaults(func=cmd_view)
    p.add_argument("session", help="a session id or an .rrd file")
    p.add_argument("--port", type=int, help="gRPC port (default: a free one)")
    p.add_argument("--web-port", type=int, help="web viewer port (default: a free one)")
    add_store(p)
