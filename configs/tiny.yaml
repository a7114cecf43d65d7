# Tiny build for tests and smoke runs: 2 samples of each type, coarse meshes and a short,
# cheap drape (most samples end "failed" with a reason: that is what tests need to see).
name: tiny
garment_types: [shirt, skirt, kimono]
samples_per_type: 2
body: {mode: shape_space, scale: 1.0}
resolution: coarse
sketches_per_drape: 2
sketch_size: 224
test_fraction: 0.05
seed: 0
store: out/datasets/tiny.zarr
mlflow_uri: null          # null: sqlite next to a local store (out/datasets/mlflow.db)
time_budget_s: 10
retry_gentler: false
drape: {substeps: 4, min_frames: 8, max_frames: 20}
max_task_retries: 3
workers: 2
progress_interval_s: 5
