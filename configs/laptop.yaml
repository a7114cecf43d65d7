# A laptop build: a few hundred samples (100 per type) at coarse resolution.
# Roughly 0.5-1 CPU-minute per sample: about 2-4 hours on 2 cores, under an hour on 8.
name: laptop
garment_types: [shirt, skirt, kimono]
samples_per_type: 100
body: {mode: shape_space, scale: 1.0}
resolution: coarse
sketches_per_drape: 3
sketch_size: 224
test_fraction: 0.05
seed: 0
store: out/datasets/laptop.zarr
mlflow_uri: null
time_budget_s: 90
retry_gentler: true
drape: {}
max_task_retries: 3
workers: null
progress_interval_s: 30
