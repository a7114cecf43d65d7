# The next shared dataset (issue 20): 2,000 drapes per type at coarse resolution.
# Goal: under 3 hours on this 2-core machine, under 30 minutes on 16 cores.
#
# Estimate (benchmarks/estimate_build.py configs/shared.yaml --samples 4 --workers 2; a short
# real build of this config, extrapolated: one drape task per core, tasks scale per core,
# time = samples x (drape CPU + other task CPU + per-task overhead) / cores + start-up):
# measured 2026-12-21 20:29 on main with issue 20's replayed steps, gated untangling (latched from
# the first crossing), one model build per drape and our own body contacts; 4 samples per type,
# 2 workers, machine quiet (the tasks got 97 % of a core):
#   drape CPU s per sample (mean of 4): shirt 2.5, skirt 1.8, kimono 1.8 (12 of 12 ok);
#   besides the drape 0.13 s (spec, 3 sketches, writes) + 0.16 s outside the tasks; 3.91 core-hours
#   cores   hours, a whole core per task
#       2   1.96
#      16   0.25  (15 min)
#      64   0.06  (4 min)
# Both goals hold (under 3 h on 2 cores, under 30 min on 16). Before that work (cf350ee, the same
# command at 3 samples on a machine at load ~4.5) it was 10.8 core-hours: 5.4 h on 2 cores, 41 min
# on 16. 12 samples is a small sample: the ok rate of 2,000 per type and the retries it costs
# (time_budget_s 60, retry_gentler) can move the figure; re-run the command with --samples 20
# before a long build.
#
# batch_size (garments per Newton model, issue 20 item 3) is not set: batching was built and
# measured on the branch gbatch but is not merged (see issue 20's note).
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
