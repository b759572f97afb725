"""write_recording: a session's stages → ``<session>/recording.rrd``, atomically.

The recording is derived: it is rebuilt from the session's files at any time and nothing
reads it back into the store (a .rrd opens only in the same or the next Rerun version).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import rerun as rr

from ovgrasp_studio import atomic
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.escape import for_terminal
from ovgrasp_studio.recording import log_generation, log_grounding, log_info, log_ranking, log_rollouts, log_scene
from ovgrasp_studio.recording.blueprint import Layout, build_blueprint, plan_layout
from ovgrasp_studio.recording.data import Note, SessionData
from ovgrasp_studio.recording.log_ranking import RankingPaths
from ovgrasp_studio.session import Session, SessionStore

APPLICATION_ID = "ovgrasp-studio"
RECORDING_NAME = "recording.rrd"


def _open(session, store_root) -> tuple[Session, bool]:
    if isinstance(session, Session):
        return session, False
    if isinstance(session, str):
        return SessionStore(store_root).open(session), True
    raise InvalidInputError(f"expected a Session or a session id, got {type(session).__name__}")


def _guarded(data: SessionData, what: str, fn, *args):
    """A corrupt or malformed stage file costs its own part of the recording, not the whole
    recording; the note names it (and the CLI prints the notes)."""
    try:
        return fn(*args)
    except OvgraspError as exc:
        data.note("ERROR", f"{what} left out: {exc}")
    except (KeyError, ValueError, IndexError, TypeError, AttributeError) as exc:  # a file not in the documented format
        data.note("ERROR", f"{what} left out: malformed stage file ({type(exc).__name__}: {exc})")
    return None


def log_session(rec: rr.RecordingStream, data: SessionData, ranked_order: list[int] | None) -> None:
    """Every part of the session, one function per thing logged."""
    log_scene.log_world_frame(rec)
    _guarded(data, "the point cloud", log_scene.log_cloud, rec, data)
    _guarded(data, "the table", log_scene.log_table, rec, data)
    _guarded(data, "the scene segmentation", log_scene.log_segmentation, rec, data)
    _guarded(data, "the camera image", log_scene.log_camera_image, rec, data)
    _guarded(data, "the views and SAM masks", log_grounding.log_views, rec, data)
    _guarded(data, "S(p) and P_target", log_grounding.log_point_scores, rec, data)
    _guarded(data, "the denoising trajectory", log_generation.log_trajectory, rec, data)
    _guarded(data, "the noise plots", log_generation.log_noise_plots, rec, data)
    _guarded(data, "the ranking", log_ranking.log_ranking, rec, data, RankingPaths.main())
    for name, info in data.variants().items():
        _guarded(data, f"variant {name}", log_variant, rec, data, name, info)
    _guarded(data, "the rollouts", log_rollouts.log_rollouts, rec, data, ranked_order)
    _guarded(data, "the summary", log_info.log_summary, rec, data)   # last: it lists every note
    log_info.log_notes(rec, data)


def log_variant(rec: rr.RecordingStream, data: SessionData, name: str, info: dict) -> None:
    paths = RankingPaths.variant(name, info)
    tau_s = (info.get("params") or {}).get("tau_s")
    if tau_s is not None and data.session.has("fuse", "point_scores.npy") and data.files.has_points():
        points = data.files.points()
        radius = data.cached("radius", lambda: log_scene.point_radius(points))
        root = paths.grasps.rsplit("/", 1)[0]
        log_grounding.log_target(rec, f"{root}/target", points, data.files.point_scores(), float(tau_s), radius)
    log_ranking.log_ranking(rec, data, paths)


def write_recording(session: Session | str, path: str | os.PathLike | None = None, *, store_root=None,
                    notes: list[Note] | None = None) -> Path:
    """(Re)write the session's Rerun recording; returns its path (default ``<session>/recording.rrd``).

    ``session`` is an open Session or a session id (opened read-only from ``store_root``).
    Stages that are missing are left out and named in the recording's text log; ``notes``,
    when given, receives the same list.
    """
    session, opened = _open(session, store_root)
    try:
        target = Path(path) if path is not None else session.path / RECORDING_NAME
        # inside the session: never through a symlink; written without the lock, so its temp
        # file carries our pid and no writer's sweep removes it while we live (atomic.py)
        root = session.store.root if path is None else None
        data = SessionData(session)
        ranked_order = _guarded(data, "the ranking order", data.files.ranked_order)
        layout = _guarded(data, "the camera framing", plan_layout, data, ranked_order) or Layout()
        blueprint = build_blueprint(layout)
        tmp = atomic.create_temp(target, root=root)
        try:
            rec = rr.RecordingStream(APPLICATION_ID, recording_id=session.id)
            rec.set_log_time_enabled(False)      # identical sessions give identical recordings
            rec.set_log_tick_enabled(False)
            rec.save(str(tmp), default_blueprint=blueprint)
            rec.send_recording_name(session.id)
            log_session(rec, data, ranked_order)
            rec.flush()
            rec.disconnect()
            atomic.commit(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        if notes is not None:
            notes.extend(data.notes)
        return target
    finally:
        if opened:
            session.close()


def record_result(result: dict, *, store_root=None, progress: bool = True) -> dict:
    """Write the recording of the session a run, a resume or a re-rank just returned, and say so in
    ``result`` (``recording``, ``timings_ms.record``). The pipeline never writes recordings itself
    (it knows nothing above it); its callers do, through this.

    The .rrd is derived: a failure to write it is reported on stderr, never fatal to the run, and
    ``ovgrasp-studio record SESSION`` retries it.
    """
    started = time.perf_counter()
    notes: list[Note] = []
    try:
        result["recording"] = str(write_recording(result["session"], store_root=store_root, notes=notes))
    except Exception as exc:  # noqa: BLE001 - the session is complete and intact either way
        print(f"warning: recording not written ({type(exc).__name__}: {for_terminal(exc)}); "
              f"retry with `ovgrasp-studio record {for_terminal(result['session'])}`", file=sys.stderr, flush=True)
    if progress:                                # notes quote the session's files
        for note in notes:
            print(f"recording: {note.level}: {for_terminal(note.text)}", file=sys.stderr, flush=True)
    result.setdefault("timings_ms", {})["record"] = round((time.perf_counter() - started) * 1e3, 3)
    return result
