"""What one drape task of a build asks Ray for, by the build's ``device``.

On the CPU a task takes one CPU (a Warp CPU kernel runs on one thread). On
CUDA it takes one CPU (its Python) and ``gpus_per_task`` of a GPU, so that
several drapes share one card. ``auto`` means CUDA when the Ray cluster has
GPUs, else the CPU; ``cuda`` on a cluster without GPUs is one clear error
(Ray would otherwise queue the tasks for ever).

Pure (no Ray import): the driver passes ``ray.cluster_resources()``.
"""

from __future__ import annotations

from garment_ops.dataset.config import BuildConfig
from garment_ops.errors import GarmentError


def build_device(config: BuildConfig, cluster: dict) -> str:
    """"cpu" or "cuda": the device the build's drapes run on, from the config's
    cpu | cuda | auto and the cluster's resources ``{"GPU": count, ...}``."""
    gpus = float(cluster.get("GPU", 0.0) or 0.0)
    if config.device == "cpu":
        return "cpu"
    if gpus > 0:
        return "cuda"
    if config.device == "auto":
        return "cpu"
    raise GarmentError("device cuda: the Ray cluster has no GPU (ray.cluster_resources() lists none); "
                       "use device cpu or auto")


def task_resources(config: BuildConfig, cluster: dict) -> tuple[BuildConfig, dict]:
    """The config with its device resolved (what the tasks and the report see) and
    the Ray options of one drape task: ``{"num_cpus": 1}`` plus ``num_gpus`` on CUDA."""
    device = build_device(config, cluster)
    options: dict = {"num_cpus": 1}
    if device == "cuda":
        options["num_gpus"] = config.gpus_per_task
    return config.replace(device=device), options
