# Runtime env of a dataset build job:
#   ray job submit --address http://HEAD:8265 --working-dir . --runtime-env cluster/runtime_env.yaml -- \
#       python -m workflows.build_dataset --config configs/paper.yaml
# The code comes from the working dir (filtered by .rayignore); dependencies come from the
# image (cluster/Dockerfile), so nothing is pip-installed per job.
env_vars:
  RAY_USAGE_STATS_ENABLED: "0"
  MLFLOW_DISABLE_TELEMETRY: "true"
  # Warp kernels compiled into the image at build time (see Dockerfile)
  WARP_CACHE_PATH: /opt/warp-cache
  # set GARMENT_CODE_VERSION=$(git describe --always --dirty) on submit to record the commit
  # (the job's working dir is a copy without .git)
