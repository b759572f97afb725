"""MuJoCo rollouts of the stored top-N grasps on the ``sim_time`` timeline.

Each rollout gets its own subtree ``/world/rollouts/grasp_<k>``: the object mesh (from the
object library, via the session's inputs) logged static once in the object frame and moved
by one Transform3D per step; the hand as boxes (gripper.hand_boxes) in the hand frame, the
palm static and the fingers per step as the opening changes. Everything per step goes in
with send_columns, one call per entity.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.escape import for_terminal
from ovgrasp_studio.pipeline.wording import outcome_words
from ovgrasp_studio.recording import colors
from ovgrasp_studio.recording.data import SessionData

TIMELINE = "sim_time"
ROOT = "/world/rollouts"


def rollout_root(candidate: int) -> str:
    return f"{ROOT}/grasp_{candidate}"


def rollout_candidates(data: SessionData, ranked_order: list[int] | None = None) -> list[int]:
    """Candidates with a stored rollout, in ranking order where known."""
    found = data.files.rollout_candidates()
    position = {k: i for i, k in enumerate(ranked_order or [])}
    return sorted(found, key=lambda k: (position.get(k, len(position)), k))


def object_model(data: SessionData):
    """The ObjectModel the simulation used (from the session's own copies), or None."""
    def load():
        from ovgrasp_studio.pipeline.source import Source

        try:
            return Source.from_inputs(dict(data.inputs)).object_model(data.session.path)
        except (OvgraspError, OSError) as exc:
            data.note("WARN", f"rollouts: the object mesh could not be loaded ({exc}); the hand is shown alone")
            return None
    return data.cached("object_model", load)


def _quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(np.asarray(rotations, np.float64)).as_quat().astype(np.float32)


def _send_poses(rec: rr.RecordingStream, path: str, times: np.ndarray, poses: np.ndarray) -> None:
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=times)],
                     columns=rr.Transform3D.columns(translation=poses[:, :3, 3].astype(np.float32),
                                                    quaternion=_quaternions_xyzw(poses[:, :3, :3])))


def part_vertex_colors(obj, target_part: str | None) -> np.ndarray:
    """Per-vertex colour: the asked-for part (ground truth) stands out from the rest."""
    faces = np.asarray(obj.mesh.faces)
    vertex_part = np.full(len(obj.mesh.vertices), -1, np.int64)
    vertex_part[faces.ravel()] = np.repeat(obj.face_part, 3)
    target = obj.part_names.index(target_part) if target_part in obj.part_names else -2
    return np.where((vertex_part == target)[:, None], colors.TARGET_PART, colors.OTHER_PART).astype(np.uint8)


def log_object_mesh(rec: rr.RecordingStream, path: str, obj, target_part: str | None) -> None:
    mesh = obj.mesh
    rec.log(path, rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                            triangle_indices=np.asarray(mesh.faces, np.uint32),
                            vertex_normals=np.asarray(mesh.vertex_normals, np.float32),
                            vertex_colors=part_vertex_colors(obj, target_part)), static=True)


def log_hand(rec: rr.RecordingStream, path: str, times: np.ndarray, hand_poses: np.ndarray, width: np.ndarray) -> None:
    _send_poses(rec, path, times, hand_poses)
    palm = gripper.palm_boxes()
    rec.log(f"{path}/palm", rr.Boxes3D(centers=[b.center for b in palm], half_sizes=[b.half_extents for b in palm],
                                       colors=colors.HAND, fill_mode="solid"), static=True)
    fingers = [gripper.finger_boxes(float(np.clip(w, 0.0, gripper.MAX_WIDTH))) for w in width]
    n = len(fingers[0])
    rec.log(f"{path}/fingers", rr.Boxes3D.from_fields(colors=colors.HAND, fill_mode="solid"), static=True)
    rec.send_columns(f"{path}/fingers", indexes=[rr.TimeColumn(TIMELINE, duration=times)],
                     columns=rr.Boxes3D.columns(centers=np.array([[b.center for b in f] for f in fingers]).reshape(-1, 3),
                                                half_sizes=np.array([[b.half_extents for b in f] for f in fingers])
                                                .reshape(-1, 3)).partition([n] * len(fingers)))


def outcome_text(data: SessionData, candidate: int) -> str:
    outcomes = data.files.outcomes()
    if outcomes is None or outcomes[candidate] is None:
        return "not simulated"
    o = outcomes[candidate]
    semantic_ok = None
    if data.session.stage_status("judge") == "complete" and data.session.has("judge", "candidates.parquet"):
        judged = data.files.judged("judge")
        rows = np.flatnonzero(np.asarray(judged["idx"]) == candidate)
        semantic_ok = bool(judged["semantic_ok"][rows[0]]) if len(rows) else None
    words = outcome_words(o, semantic_ok, (data.files.target(required=False) or {}).get("part"))
    return for_terminal(words + (f" ({o['detail']})" if o.get("detail") else ""))


def log_rollouts(rec: rr.RecordingStream, data: SessionData, ranked_order: list[int] | None) -> list[int]:
    """Log every stored rollout; returns the candidates logged (ranking order)."""
    if not data.ready("rollouts", what="MuJoCo rollouts"):
        return []
    candidates = rollout_candidates(data, ranked_order)
    if not candidates:
        data.note("INFO", "stage 'rollouts' stored no rollout (every top-N grasp collided at the start)")
        return []
    obj = object_model(data)
    target = data.files.target(required=False)
    logged = []
    for k in candidates:
        r = data.files.rollout(k)
        times = np.asarray(r["times"], np.float64)
        if not len(times):
            continue
        root = rollout_root(k)
        rank = (ranked_order.index(k) + 1) if ranked_order and k in ranked_order else None
        rec.log(root, rr.AnyValues(description=f"grasp {k}" + (f" (rank {rank})" if rank else "")
                                   + f": {outcome_text(data, k)}"), static=True)
        if obj is not None:
            _send_poses(rec, f"{root}/object", times, np.asarray(r["object_poses"], np.float64))
            log_object_mesh(rec, f"{root}/object/mesh", obj, target and target.get("part"))
        log_hand(rec, f"{root}/hand", times, np.asarray(r["hand_poses"], np.float64), np.asarray(r["width"]))
        logged.append(k)
    return logged
