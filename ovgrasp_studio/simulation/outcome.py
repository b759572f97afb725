"""What a grasp trial produced: a frozen, JSON-safe record (and an optional rollout)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL

# Every outcome has exactly one reason, the first check it failed (docs/simulation.md):
#   success              held through the shake and the hold
#   collision_at_start   the open hand at the grasp pose penetrates the object or the table
#   approach_collision   (v2) the open hand touches the object or the table on its way in
#   no_contact           after closing, a finger (or both) touches nothing
#   knocked_over         (v2) the closing fingers tipped the object over (> max_rotation_deg) before holding it
#   slipped_during_lift  lost, moved or turned in the hand during the lift
#   dropped_in_shake     lost, moved or turned in the hand in the shake or the hold
# New reasons are appended, so a reason's index (datagen's int8 codes) never changes.
REASONS = ("success", "collision_at_start", "no_contact", "slipped_during_lift", "dropped_in_shake",
           "approach_collision", "knocked_over")
PROTOCOL_2_REASONS = ("approach_collision", "knocked_over")


def outcome_protocol(record: dict) -> int:
    """The trial protocol an outcome record was judged by (records before protocol 2 carry none)."""
    return int(record.get("protocol", 1))


def check_protocol(records, where: str, *, expected: int = TRIAL_PROTOCOL, hint: str | None = None) -> int | None:
    """Refuse outcome records judged by another trial protocol than ``expected`` (None when empty)."""
    found = sorted({outcome_protocol(r) for r in records if r is not None})
    if not found:
        return None
    if found != [expected]:
        raise InvalidInputError(
            f"{where} holds outcomes of trial protocol {', '.join(map(str, found))}, "
            f"and they would be mixed with protocol {expected}'s; the two are never mixed",
            hint=hint or "what it holds can still be read as it is; re-simulate it (a new session, or a new "
                         "--out for a bench run) to compare it with this protocol (docs/simulation.md, 'Protocols')")
    return expected


@dataclass(frozen=True, eq=False)
class Rollout:
    """The trial's motion, subsampled (about rollout_hz) for logging to Rerun.

    times (T,) s since the trial started; hand_poses and object_poses (T, 4, 4) world frame
    (hand frame of ovgrasp_studio.gripper, object frame of ObjectModel); width (T,) m between the pads.
    """

    times: np.ndarray
    hand_poses: np.ndarray
    object_poses: np.ndarray
    width: np.ndarray

    def __post_init__(self):
        t = len(self.times)
        if self.hand_poses.shape != (t, 4, 4) or self.object_poses.shape != (t, 4, 4) or self.width.shape != (t,):
            raise InvalidInputError(
                f"rollout arrays disagree: times {self.times.shape}, hand {self.hand_poses.shape}, "
                f"object {self.object_poses.shape}, width {self.width.shape}"
            )

    def __eq__(self, other) -> bool:
        if not isinstance(other, Rollout):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ("times", "hand_poses", "object_poses", "width"))

    def to_dict(self) -> dict:
        return {
            "times": self.times.tolist(),
            "hand_poses": self.hand_poses.tolist(),
            "object_poses": self.object_poses.tolist(),
            "width": self.width.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> "Rollout":
        try:
            return cls(
                times=np.asarray(data["times"], np.float64),
                hand_poses=np.asarray(data["hand_poses"], np.float32).reshape(-1, 4, 4),
                object_poses=np.asarray(data["object_poses"], np.float32).reshape(-1, 4, 4),
                width=np.asarray(data["width"], np.float32),
            )
        except (KeyError, ValueError, TypeError) as err:
            raise InvalidInputError(f"malformed rollout record: {err}", hint="it must hold times, hand_poses, object_poses, width") from None


@dataclass(frozen=True)
class TrialOutcome:
    success: bool
    reason: str                                  # one of REASONS
    drift_m: float                               # object CoM motion in the hand frame when judged
    finger_parts: tuple[str | None, str | None]  # (left, right): part each finger touched after closing
    detail: str = ""                             # a human sentence: what collided, what slipped
    seed: int = 0
    rollout: Rollout | None = None
    # (left, right): object-frame centre of pressure (m) of each finger's contacts after closing,
    # None where it touched nothing (and in records written before positions were stored)
    finger_points: tuple[tuple[float, float, float] | None, tuple[float, float, float] | None] = (None, None)
    rotation_deg: float = 0.0                    # object rotation in the hand frame when judged (knocked_over: its tilt; 0 in old records)
    protocol: int = TRIAL_PROTOCOL               # the trial protocol that judged it (records without one: 1)

    def __post_init__(self):
        if self.protocol not in (1, 2):
            raise InvalidInputError(f"unknown trial protocol {self.protocol!r} in an outcome", hint="1 or 2")
        if self.protocol == 1 and self.reason in PROTOCOL_2_REASONS:
            raise InvalidInputError(f"reason {self.reason!r} does not exist in trial protocol 1")
        if self.reason not in REASONS:
            raise InvalidInputError(f"unknown trial outcome reason {self.reason!r}", hint=f"one of {', '.join(REASONS)}")
        if self.success != (self.reason == "success"):
            raise InvalidInputError(f"success={self.success} contradicts reason {self.reason!r}")
        if len(self.finger_points) != 2 or any(p is not None and len(p) != 3 for p in self.finger_points):
            raise InvalidInputError(f"finger_points must be (left, right) of None or (x, y, z), got {self.finger_points!r}")

    def to_dict(self) -> dict:
        return {
            "success": bool(self.success),
            "reason": self.reason,
            "drift_m": float(self.drift_m),
            "finger_parts": list(self.finger_parts),
            "finger_points": [None if p is None else [float(x) for x in p] for p in self.finger_points],
            "detail": self.detail,
            "seed": int(self.seed),
            "rotation_deg": float(self.rotation_deg),
            "protocol": int(self.protocol),
            "rollout": None if self.rollout is None else self.rollout.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> "TrialOutcome":
        try:
            parts = data["finger_parts"]
            if len(parts) != 2:
                raise ValueError("finger_parts needs two entries (left, right)")
            points = data.get("finger_points") or (None, None)
            if len(points) != 2:
                raise ValueError("finger_points needs two entries (left, right)")
            return cls(
                success=bool(data["success"]),
                reason=str(data["reason"]),
                drift_m=float(data["drift_m"]),
                finger_parts=(parts[0], parts[1]),
                detail=str(data.get("detail", "")),
                seed=int(data.get("seed", 0)),
                rollout=None if data.get("rollout") is None else Rollout.from_dict(data["rollout"]),
                finger_points=tuple(None if p is None else tuple(float(x) for x in p) for p in points),
                rotation_deg=float(data.get("rotation_deg", 0.0)),
                protocol=outcome_protocol(data),
            )
        except (KeyError, ValueError, TypeError) as err:
            raise InvalidInputError(f"malformed trial outcome record: {err}", hint="write it with TrialOutcome.to_dict()") from None
