"""Branch A of the paper: SE(3) diffusion grasp generation and the Q_geo discriminator.

    encoder    pointnet2.py    PointNet++ (FPS, ball query, set abstraction) in plain torch
    denoiser   denoiser.py     eps_theta(G_s, s, c) with cross-attention to local tokens
    model      model.py        encoder + denoiser + schedule, GeneratorConfig
    process    schedule.py, diffusion.py   noise levels, q(G_s | G_0), the loss of Eq. (1)
    samplers   schedulers.py   DDPM (ancestral) and DDIM (deterministic) behind one interface
    sampling   sampling.py     sample_grasps -> SampleResult (poses, trajectory, noise levels)
    Q_geo      qgeo.py         local-cloud grasp quality network and its BCE loss
    storage    checkpoint.py   safetensors + JSON config
    training   train.py, dataset.py   seeded AdamW + cosine loops over any GraspDataset
    plots      plots.py        loss-curve PNG of a training history

Design notes: docs/generation.md.
"""

from ovgrasp_studio.generation.checkpoint import (
    default_checkpoint,
    load_checkpoint,
    load_generator,
    load_qgeo,
    save_checkpoint,
)
from ovgrasp_studio.generation.dataset import GraspDataset, GraspSample, InMemoryGraspDataset
from ovgrasp_studio.generation.diffusion import add_noise, diffusion_loss
from ovgrasp_studio.generation.model import GeneratorConfig, GraspDiffusionModel
from ovgrasp_studio.generation.plots import save_loss_curve
from ovgrasp_studio.generation.qgeo import QGeo, QGeoConfig, qgeo_loss, score_grasps
from ovgrasp_studio.generation.sampling import SampleResult, sample_grasps
from ovgrasp_studio.generation.schedulers import DDIMScheduler, DDPMScheduler, make_scheduler
from ovgrasp_studio.generation.train import (
    TrainConfig,
    TrainResult,
    evaluate_qgeo,
    train_discriminator,
    train_generator,
)

__all__ = [
    "DDIMScheduler", "DDPMScheduler", "GeneratorConfig", "GraspDataset", "GraspDiffusionModel", "GraspSample",
    "InMemoryGraspDataset", "QGeo", "QGeoConfig", "SampleResult", "TrainConfig", "TrainResult", "add_noise",
    "default_checkpoint", "diffusion_loss", "evaluate_qgeo", "load_checkpoint", "load_generator", "load_qgeo",
    "make_scheduler", "qgeo_loss", "sample_grasps", "save_checkpoint", "save_loss_curve", "score_grasps", "train_discriminator",
    "train_generator",
]
