"""Grasp data generation verified in MuJoCo (issue 3, item 2).

    antipodal.py    antipodal candidates from mesh points and normals (friction cone, ray casting)
    feasibility.py  table-plane and hand/mesh overlap checks (object frame, open hand)
    negatives.py    perturbed copies of positives (1-3 cm, 10-30 deg) for Q_geo's negatives
    instance.py     one instance: candidates -> MuJoCo trials -> positives, perturbed trials
    config.py       DatagenConfig (everything that decides the labels) and DATASET_VERSION
    dataset.py      the on-disk format (one npz + JSON per instance, a manifest) and its reader
    generate.py     generate_dataset: the parallel, resumable driver (`ovgrasp-studio datagen`)
    views.py        partial single-view clouds paired with the grasps, cached renders
    reader.py       GraspViewDataset: generation.GraspSample samples for training

Dataset card: data/grasps/README.md.
"""

from ovgrasp_studio.datagen.antipodal import AntipodalCandidates, AntipodalConfig, sample_antipodal
from ovgrasp_studio.datagen.config import DATASET_VERSION, DatagenConfig
from ovgrasp_studio.datagen.dataset import (
    KINDS,
    InstanceGrasps,
    finished_instances,
    read_instance,
    read_manifest,
    write_instance,
)
from ovgrasp_studio.datagen.generate import CAT10, DatasetSummary, generate_dataset
from ovgrasp_studio.datagen.instance import generate_instance
from ovgrasp_studio.datagen.negatives import PerturbConfig, perturb_poses, perturbed_candidates

__all__ = [
    "AntipodalCandidates", "AntipodalConfig", "CAT10", "DATASET_VERSION", "DatagenConfig", "DatasetSummary",
    "InstanceGrasps", "KINDS", "PerturbConfig", "finished_instances", "generate_dataset", "generate_instance",
    "perturb_poses", "perturbed_candidates", "read_instance", "read_manifest", "sample_antipodal", "write_instance",
]
