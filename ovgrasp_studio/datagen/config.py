"""Everything that decides an instance's labels, in one frozen record with a stable hash.

A finished instance file stores the hash of the config that made it; a resumed run skips an
instance only when the hash matches, so a changed sampler or trial calibration never mixes
silently with old labels.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

from ovgrasp_studio.datagen.antipodal import AntipodalConfig
from ovgrasp_studio.datagen.negatives import PerturbConfig
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.simulation.params import TrialParams

DATASET_VERSION = "grasps-v1"


@dataclass(frozen=True)
class DatagenConfig:
    positives: int = 100                 # verified antipodal positives wanted per instance
    sampler: AntipodalConfig = field(default_factory=AntipodalConfig)
    perturb: PerturbConfig = field(default_factory=PerturbConfig)
    trial: TrialParams = field(default_factory=TrialParams)
    first_round_contacts: int = 500      # surface contacts drawn in the first sampling round
    max_contacts: int = 400_000          # give up sampling an instance after this many contacts
    max_trials_per_positive: int = 20    # trial budget: positives * this many antipodal trials

    def __post_init__(self):
        if self.positives < 1:
            raise InvalidInputError(f"positives per instance must be at least 1, got {self.positives}",
                                    hint="e.g. grasps_per_instance=100")
        if min(self.first_round_contacts, self.max_contacts, self.max_trials_per_positive) < 1:
            raise InvalidInputError("sampling and trial budgets must be positive")

    def to_dict(self) -> dict:
        return {
            "dataset_version": DATASET_VERSION,
            "positives": self.positives,
            "sampler": self.sampler.to_dict(),
            "perturb": self.perturb.to_dict(),
            "trial": self.trial.to_dict(),
            "first_round_contacts": self.first_round_contacts,
            "max_contacts": self.max_contacts,
            "max_trials_per_positive": self.max_trials_per_positive,
        }

    def digest(self) -> str:
        """sha256 (16 hex digits) of the canonical JSON of to_dict()."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]
