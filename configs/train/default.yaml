# Joint training of the shared shape space: one model per garment type, registered in MLflow
# as garment-<type> (alias candidate). Start here with a store of a few hundred samples per type
# (e.g. ../shared/datasets/train-v1.zarr, or one built from configs/laptop.yaml).
name: shape-space
store: out/datasets/laptop.zarr      # --store overrides; a path or an fsspec URL (s3://...)
garment_types: [shirt, skirt, kimono]
model:
  feature: hog            # hog: the fixed 6,084-d HOG; cnn: a small CNN trained end to end
  latent_dim: 100         # K
  n_pca: 200              # mesh PCA coefficients (fewer when the train split is smaller)
  s2l_width: 256
  sketch_pca: 384         # the encoder sees the HOG's whitened PCA (0: the raw 6,084-d HOG)
  s2l_dropout: 0.3
  norm: none              # batch: the paper's BatchNorm (memorises on a few hundred drapes)
  residual: true
  linear_path: true       # each mapping = a linear map + blocks that learn what it misses
  init: ridge             # start every linear map at its closed-form ridge solution (random: the paper's)
epochs: 300               # at most; early stopping on the validation part usually ends sooner
batch_size: 64
lr: 0.0003                # Adam (the blocks only; the closed-form linear maps stay fixed)
lr_schedule: cosine
min_lr_fraction: 0.02
weight_decay: 0.00001
loss_weights: [1, 1, 1, 1]     # w1..w4: P from S, M from S, M from P, P from P (targets normalised: each term starts near 1/12)
early_stop_on: loss       # the sum of the terms on the validation part
patience: 60
val_fraction: 0.1
seed: 0
style_epochs: 150         # the Siamese style metric, trained after the joint model
baseline: true            # also train the direct S -> M baseline for evaluation
workers: 1                # Ray Train workers (DDP over CPUs; use_gpu on a cluster with GPUs)
use_gpu: false
threads_per_worker: 1
mlflow_uri: null          # null: sqlite next to a local store (or ./out when that is read-only)
mlflow_experiment: garment-shape-space
register: true
storage_path: null        # Ray Train checkpoints; null: train_runs/ next to the store
checkpoint_every: 1
eval_simulate: 0
