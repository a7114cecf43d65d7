"""garment_ops.dataset: the build config, sample specs and splits, and the Zarr v3 store schema.

Pure: no Ray and no MLflow here (``workflows/build_dataset.py`` runs builds on Ray).

    config = load_config("configs/tiny.yaml")          # one typed BuildConfig
    spec = make_spec(config, "skirt", 7)               # sample 7 of skirts: from (seed, type, index) alone
    prepare(config, "out/ds.zarr", code_version)       # create or grow the store (driver)
    summary("out/ds.zarr")                             # counts per type, status, split; reasons; sizes
"""

from .config import TYPES, BodySampling, BuildConfig, from_dict, load_config
from .specs import SampleSpec, augment_seeds, make_spec, sample_seed, split_of, splits
from .info import summary
from .samples import SampleRecord, read_sample, write_sample
from .store import FAILED, OK, PENDING, SCHEMA, SCHEMA_VERSION, STATUS_NAMES, open_root, prepare, reason_codes

__all__ = [
    "TYPES", "BodySampling", "BuildConfig", "from_dict", "load_config", "SampleSpec", "augment_seeds", "make_spec",
    "sample_seed", "split_of", "splits", "FAILED", "OK", "PENDING", "SCHEMA", "SCHEMA_VERSION", "STATUS_NAMES",
    "SampleRecord", "open_root", "prepare", "read_sample", "reason_codes", "summary", "write_sample",
]
