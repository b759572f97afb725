"""MuJoCo grasp trials with a free Panda hand: one trial, batches on all cores, outcome records.

    run_trial(obj, grasp)            -> TrialOutcome
    run_trials(obj, grasps (K,4,4))  -> list[TrialOutcome]  (multiprocessing, tqdm on stderr)

Protocol (TRIAL_PROTOCOL, default 2: table, approach, rotation in the hand) and calibration:
docs/simulation.md.
"""

from ovgrasp_studio.simulation.batch import run_trials
from ovgrasp_studio.simulation.outcome import REASONS, Rollout, TrialOutcome, check_protocol
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL, TrialParams
from ovgrasp_studio.simulation.scene import TrialScene, build_spec
from ovgrasp_studio.simulation.trial import run_trial

__all__ = ["REASONS", "TRIAL_PROTOCOL", "Rollout", "TrialOutcome", "TrialParams", "check_protocol", "TrialScene", "build_spec", "run_trial", "run_trials"]
