# The main job's dataset (garment studio): 10 of each type at coarse resolution, each on its own
# sampled body, draped with Newton and drawn as 3 sketches; ~7 minutes on 2 cores. Enough to
# try the designers' UI end to end; configs/laptop.yaml makes a dataset worth designing with.
name: studio
garment_types: [shirt, skirt, kimono]
samples_per_type: 10
body: {mode: shape_space, scale: 1.0}
resolution: coarse
sketches_per_drape: 3
sketch_size: 224
test_fraction: 0.05
seed: 0
store: out/datasets/studio.zarr
mlflow_uri: null          # sqlite next to the store: out/datasets/mlflow.db
time_budget_s: 60
retry_gentler: false
drape: {}
max_task_retries: 3
workers: null             # all CPUs of this machine
progress_interval_s: 15
