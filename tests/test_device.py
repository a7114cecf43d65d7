"""The device option (issue 20): cpu | cuda | auto in a build config and on
``garment drape``. Nothing here needs a GPU: on this CPU-only machine ``auto`` is
the CPU and asking for CUDA is one clear error; CUDA itself is not exercised."""

from __future__ import annotations

import pytest

pytest.importorskip("warp")
pytest.importorskip("zarr")

from garment_ops.dataset import config as C  # noqa: E402
from garment_ops.dataset import store as S  # noqa: E402
from garment_ops.dataset.pipeline import drape_settings  # noqa: E402
from garment_ops.drape import Draper, DrapeSettings  # noqa: E402
from garment_ops.drape.device import DeviceError, cuda_available, resolve_device  # noqa: E402
from garment_ops.drape.settings import settings_with  # noqa: E402
from garment_ops.errors import GarmentError, ParameterError  # noqa: E402
from workflows.resources import task_resources  # noqa: E402

no_cuda = pytest.mark.skipif(cuda_available(), reason="a CUDA device is here: the no-GPU behaviour cannot be seen")


@no_cuda
def test_auto_is_the_cpu_and_cuda_is_one_clear_error_here():
    assert resolve_device("auto") == "cpu" and resolve_device("cpu") == "cpu"
    for ask in (lambda: resolve_device("cuda"), lambda: Draper(DrapeSettings(device="cuda"))):
        with pytest.raises(DeviceError) as exc:
            ask()
        msg = str(exc.value)
        assert "\n" not in msg and "cuda" in msg and "cpu or auto" in msg
    # a build asking for auto drapes on the CPU here, cuda is refused before any drape
    assert drape_settings(C.from_dict({"device": "auto"})).device == "cpu"
    with pytest.raises(DeviceError):
        drape_settings(C.from_dict({"device": "cuda"}))


@no_cuda
def test_garment_drape_device_cuda_is_one_clear_line(tmp_path):
    from test_bad_inputs import assert_one_line_error

    line = assert_one_line_error(["drape", "skirt", "--device", "cuda", "--out", str(tmp_path / "d")], str(tmp_path),
                                 "no CUDA device")
    assert "Warp CUDA warning" not in line and not (tmp_path / "d").exists()  # refused before any work


def test_device_names_are_checked():
    for bad in ("gpu", "CUDA", "", 0, None):
        with pytest.raises(GarmentError, match="device must be one of cpu, cuda, auto"):
            C.from_dict({"device": bad})
    with pytest.raises(ParameterError, match="drape setting device"):
        DrapeSettings(device="auto")  # a drape runs on a resolved device only
    with pytest.raises(GarmentError, match="drape.device"):
        C.from_dict({"drape": {"device": "cuda"}})
    assert settings_with({"iterations": 4}, DrapeSettings(device="cuda")).device == "cuda"  # kept by overrides
    assert DrapeSettings(device="cuda").gentler().device == "cuda"  # and by the retry


def test_device_round_trips_through_a_config_and_is_stored_with_the_dataset(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(f"samples_per_type: 2\ngarment_types: [skirt]\nresolution: coarse\nsketches_per_drape: 1\n"
                 f"sketch_size: 32\nstore: {tmp_path / 'ds.zarr'}\ndevice: auto\ngpus_per_task: 0.5\n")
    cfg = C.load_config(f)
    assert (cfg.device, cfg.gpus_per_task) == ("auto", 0.5)
    assert C.from_dict(cfg.to_dict()) == cfg
    S.prepare(cfg, cfg.store, "v")
    stored = S.open_root(cfg.store).attrs["config"]
    assert stored["device"] == "auto" and stored["gpus_per_task"] == 0.5
    assert C.from_dict(stored).device == "auto"
    # not part of what a sample is: the same store resumes on another device
    assert "device" not in cfg.identity()
    assert S.prepare(cfg.replace(device="cpu"), cfg.store, "v") == {"skirt": 2}


def test_ray_tasks_ask_for_a_share_of_a_gpu_only_on_cuda():
    cfg = C.from_dict({"device": "auto", "gpus_per_task": 0.25})
    on_cpu, opts = task_resources(cfg, {"CPU": 2.0})
    assert on_cpu.device == "cpu" and opts == {"num_cpus": 1}
    on_gpu, opts = task_resources(cfg, {"CPU": 16.0, "GPU": 1.0})
    assert on_gpu.device == "cuda" and opts == {"num_cpus": 1, "num_gpus": 0.25}
    assert task_resources(cfg.replace(device="cpu"), {"CPU": 16.0, "GPU": 1.0}) == (cfg.replace(device="cpu"),
                                                                                   {"num_cpus": 1})
    with pytest.raises(GarmentError, match="no GPU"):
        task_resources(cfg.replace(device="cuda"), {"CPU": 2.0})
