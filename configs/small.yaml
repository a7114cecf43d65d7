# The README's main job: a small dataset on the embedded default (a few minutes on 2 cores).
# 4 samples of each type at coarse resolution with the full drape settings.
name: small
garment_types: [shirt, skirt, kimono]
samples_per_type: 4
body: {mode: shape_space, scale: 1.0}
resolution: coarse
sketches_per_drape: 3
sketch_size: 224
test_fraction: 0.05
seed: 0
store: out/datasets/small.zarr
mlflow_uri: null          # sqlite next to the store: out/datasets/mlflow.db
time_budget_s: 60
retry_gentler: false
drape: {}
max_task_retries: 3
workers: null             # all CPUs of this machine
progress_interval_s: 15
