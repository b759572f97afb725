"""Branch A of the paper: SE(3) diffusion grasp generation and the Q_geo discriminator.

    encoder    pointnet2.py    PointNet++ (FPS, ball query, set abstraction) in plain torch
    denoiser   denoiser.py     eps_theta(G_s, s, c) with cross-attention to local tokens
    model      model.py        encoder + denoiser + schedule, GeneratorConfig
    process    schedule.py, diffusion.py   noise levels, q(G_s | G_0), the loss of Eq. (1)
    samplers   schedulers.py   DDPM (ancestral) and DDIM (deterministic) behind one interface
    sampling   sampling.py     sample_grasps -> SampleResult (poses, trajectory, noise levels)
    baseline   antipodal_cloud.py   sample_antipodal: classical friction-cone pairs on the observed cloud
    Q_geo      qgeo.py         local-cloud grasp quality network and its BCE loss
    storage    checkpoint.py   safetensors + JSON config
    training   train.py, dataset.py   seeded AdamW + cosine loops over any GraspDataset
    plots      plots.py        loss-curve PNG of a training history

The public names below load on first use (as in ``perception``), so importing a torch-free
module of this package (``temperature``) does not import torch.

Design notes: docs/generation.md.
"""

from ovgrasp_studio.lazy import lazy_exports

_EXPORTS = {
    "default_checkpoint": "checkpoint", "load_checkpoint": "checkpoint", "load_generator": "checkpoint",
    "load_qgeo": "checkpoint", "save_checkpoint": "checkpoint",
    "GraspDataset": "dataset", "GraspSample": "dataset", "InMemoryGraspDataset": "dataset",
    "add_noise": "diffusion", "diffusion_loss": "diffusion",
    "GeneratorConfig": "model", "GraspDiffusionModel": "model",
    "save_loss_curve": "plots",
    "QGeo": "qgeo", "QGeoConfig": "qgeo", "qgeo_loss": "qgeo", "score_grasps": "qgeo",
    "SampleResult": "sampling", "sample_grasps": "sampling",
    "AntipodalCloudConfig": "antipodal_cloud", "AntipodalResult": "antipodal_cloud", "sample_antipodal": "antipodal_cloud",
    "DDIMScheduler": "schedulers", "DDPMScheduler": "schedulers", "make_scheduler": "schedulers",
    "TrainConfig": "train", "TrainResult": "train", "evaluate_qgeo": "train", "train_discriminator": "train",
    "train_generator": "train",
}
__all__ = sorted(_EXPORTS)

__getattr__ = lazy_exports(__name__, _EXPORTS)
