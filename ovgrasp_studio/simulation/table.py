"""The table the object stands on in every observation.

Trial protocol 2 has this table in the simulation (its top under the object's lowest point),
so a hand at the grasp reaching into it is a start collision there too; this check rejects
such grasps before simulating, in a fraction of a millisecond, with the same reason (any box
corner below the top, where the simulation tolerates 1 mm). Protocol 1 floated the object
without a table, and this check was the only thing that kept the table out of reach.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio import gripper

TABLE_TOP_Z = 0.0   # world z of the table top (perception.scene puts it there too)
BELOW_TABLE = "the hand reaches below the table top"   # the detail of such a start collision


def depth_below_table(poses, table_z: float = TABLE_TOP_Z) -> np.ndarray:
    """(K,) how far the open hand's lowest box corner reaches below the table top (≤ 0: clear)."""
    return table_z - gripper.lowest_z(poses)


def run_trials_on_table(obj, poses, *, object_pose, seed: int = 0, progress=True) -> list:
    """TrialOutcome of each grasp of an object standing on the table: a hand that reaches below
    the table top is a start collision without simulating; the rest run in MuJoCo (all cores).
    ``progress`` as run_trials' (a caller's bar counts the grasps judged without simulating too)."""
    from ovgrasp_studio.simulation.batch import run_trials
    from ovgrasp_studio.simulation.outcome import TrialOutcome

    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    below = depth_below_table(poses) > 0.0
    outcomes: list = [TrialOutcome(success=False, reason="collision_at_start", drift_m=0.0, finger_parts=(None, None),
                                   detail=BELOW_TABLE, seed=int(seed)) if b else None
                      for b in below]
    todo = np.flatnonzero(~below)
    if hasattr(progress, "update"):
        progress.update(int(below.sum()))
    if len(todo):
        results = run_trials(obj, poses[todo], object_pose=object_pose, seeds=[int(seed)] * len(todo), progress=progress)
        for i, outcome in zip(todo, results):
            outcomes[i] = outcome
    return outcomes
