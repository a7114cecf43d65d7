"""The service's one typed config and the names and paths every part of it shares."""

from dataclasses import dataclass, fields
from pathlib import Path

from garment_ops.errors import GarmentError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_UI_DIR = REPO / "dashboards" / "web" / "dist"
APP_NAME = "garment"
"""The Serve application's name."""
ADMIN_TOKEN_ENV = "GARMENT_ADMIN_TOKEN"
"""The environment variable ``garment serve`` and the replicas read the admin token from."""


@dataclass
class ServeConfig:
    """What a deployment needs; every field can come from ``serve deploy``'s ``args``."""

    mlflow_uri: str | None = None
    """Tracking/registry URI (absolute ``sqlite:////...`` or a server); None: ``model_dir`` only."""
    alias: str = "production"
    model_dir: str | None = None
    """Instead of the registry: a model folder, or one with ``<type>/model.json`` folders."""
    types: list[str] | None = None
    """Garment types to serve (None: every type registered with ``alias``)."""
    reload_interval_s: float = 30.0
    """How often a replica checks whether the alias moved (0: only on the admin call)."""
    max_upload_bytes: int = 8 * 2**20
    max_upload_pixels: int = 4096 * 4096
    max_simulations: int = 1
    """Simulations running at once (each takes one CPU); more wait in a queue."""
    max_queued_simulations: int = 16
    simulation_budget_s: float = 240.0
    ui_dir: str | None = None
    """The built UI (None: dashboards/web/dist in this checkout)."""
    admin_token: str | None = None
    """The token ``POST /v1/admin/reload`` requires (``Authorization: Bearer <token>``); None:
    ``GARMENT_ADMIN_TOKEN`` of the replica's environment, and without that only loopback
    clients may call it. ``garment serve`` sets it whenever it binds anything but loopback."""

    @classmethod
    def from_dict(cls, d: dict | None) -> "ServeConfig":
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise GarmentError(f"unknown serve option(s) {unknown}; known: {', '.join(sorted(known))}")
        cfg = cls(**d)
        if not cfg.mlflow_uri and not cfg.model_dir:
            raise GarmentError("the service needs mlflow_uri (with alias) or model_dir")
        if cfg.mlflow_uri and cfg.mlflow_uri.startswith("sqlite:///") and not cfg.mlflow_uri.startswith("sqlite:////"):
            raise GarmentError(f"mlflow uri {cfg.mlflow_uri} is relative: give an absolute sqlite:////path/mlflow.db")
        if cfg.admin_token is not None and (not isinstance(cfg.admin_token, str) or len(cfg.admin_token) < 8
                                            or any(c.isspace() for c in cfg.admin_token)):
            raise GarmentError("admin_token: a string of 8 or more characters without spaces expected")
        if cfg.max_simulations < 1 or cfg.max_upload_bytes < 1024 or cfg.max_upload_pixels < 64 * 64:
            raise GarmentError("max_simulations >= 1, max_upload_bytes >= 1024 and max_upload_pixels >= 4096 expected")
        return cfg
