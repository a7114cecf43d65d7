# The next shared dataset (issue 20): 2,000 drapes per type at coarse resolution.
# Goal: under 3 hours on this 2-core machine, under 30 minutes on 16 cores.
#
# Estimate (benchmarks/estimate_build.py configs/shared.yaml --samples 3 --workers 2; a short
# real build of this config, extrapolated: one drape task per core, tasks scale per core,
# time = samples x (drape CPU + other task CPU + per-task overhead) / cores + start-up):
# measured 2026-12-21 on main's drape code (cf350ee + the device option), 3 samples per type,
# 2 workers, the machine shared with other sessions (load ~4.5 on 2 cores: the tasks got 46 % of a core):
#   drape CPU s per sample (mean of 3): shirt 6.5, skirt 5.8, kimono 4.9 (9 of 9 ok);
#   besides the drape 0.3 s (spec, 3 sketches, writes) + 0.5 s outside the tasks; 10.8 core-hours
#   cores   hours, a whole core per task   hours at that run's 46 % of a core
#       2   5.4                            11.2
#      16   0.68                           1.4
#      64   0.17                           0.35
# So on today's code it misses both goals (3 h on 2 cores, 30 min on 16): it needs drapes ~1.8x
# cheaper in CPU (the rest of issue 20: replayed frames, collision gating, batches). CPU seconds
# measured on a contended machine run high (two simulations per 2 cores cost ~16 % more each, and
# other sessions ran too): on a quiet machine the first column is an upper estimate. Re-run the
# command above after those land and replace these figures.
#
# batch_size (garments per Newton model, issue 20 item 3) is not set: BuildConfig has no
# such field on this branch; add it here once the batching change is merged.
name: shared
garment_types: [shirt, skirt, kimono]
samples_per_type: 2000
body: {mode: shape_space, scale: 1.0}
resolution: coarse
sketches_per_drape: 3
sketch_size: 224
test_fraction: 0.05
seed: 20
store: out/datasets/shared.zarr
mlflow_uri: null          # sqlite next to the store: out/datasets/mlflow.db
time_budget_s: 60         # CPU seconds per sample, both attempts (24 s first, 36 s gentler retry)
retry_gentler: true
drape: {}
device: cpu               # cpu | cuda | auto
max_task_retries: 3
workers: null             # all CPUs of this machine
progress_interval_s: 60
