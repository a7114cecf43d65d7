# The next shared dataset (issue 20): 2,000 drapes per type at coarse resolution.
# Goal: under 3 hours on this 2-core machine, under 30 minutes on 16 cores.
#
# Estimate (benchmarks/estimate_build.py configs/shared.yaml --samples 8 --workers 2; a short
# real build of this config, extrapolated: one drape task per core, tasks scale per core,
# time = samples x (drape CPU + other task CPU + per-task overhead) / cores + start-up):
# measured 2026-12-21 21:43 on the gate2 branch (issue 20's replayed steps, gated untangling that
# stops after 3 clean tests once per model, one model build per drape, our own body contacts);
# --samples 8, 2 workers, machine busy (load ~5: the tasks got 47 % of a core, so the CPU figures
# count, not the wall):
#   drape CPU s per sample (mean of 8): shirt 2.7 (max 7.6), skirt 1.6, kimono 1.6 (24 of 24 ok);
#   besides the drape 0.28 s (spec, 3 sketches, writes; wall, busy) + 0.11 s outside the tasks;
#   3.96 core-hours (20:29, gate on for good, 4 samples, quiet: 3.91)
#   cores   hours, a whole core per task
#       2   1.98
#      16   0.25  (15 min)
#      64   0.06  (4 min)
# Both goals hold (under 3 h on 2 cores, under 30 min on 16). Before that work (cf350ee, the same
# command at 3 samples on a machine at load ~4.5) it was 10.8 core-hours: 5.4 h on 2 cores, 41 min
# on 16. 24 samples is a small sample: the ok rate of 2,000 per type and the retries it costs
# (time_budget_s 60, retry_gentler) can move the figure; re-run the command with --samples 20
# before a long build.
#
# Built for real (2026-12-22, main 8c5f122, `garment dataset build --config configs/shared.yaml
# --workers 2`, nothing else running): 5,521 of 6,000 samples in 6,333 s wall, 52.3 samples/min
# (50-59/min throughout), stopped there with SIGTERM and resumable: the whole config at that rate
# is 1.91 h on 2 cores. ok so far: shirt 1,740 (100 failed: not_static 46, overstretched 45,
# penetration 9), skirt 1,805 (35 failed: slid_off 34, not_static 1), kimono 1,841 (0 failed).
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
