# The cluster training config (cluster/kuberay/rayjob-train.yaml): the paper-scale store on object
# storage, 4 GPU workers (DDP), checkpoints next to it.
name: shape-space
store: s3://garment-datasets/paper-v1.zarr
garment_types: [shirt, skirt, kimono]
model:
  feature: hog            # hog: the fixed 6,084-d HOG; cnn: a small CNN trained end to end
  latent_dim: 100         # K
  n_pca: 200              # mesh PCA coefficients (fewer when the train split is smaller)
  s2l_width: 512
  norm: none              # batch: the paper's BatchNorm (memorises on a few hundred drapes)
  residual: true
epochs: 300               # at most; early stopping on the validation part usually ends sooner
batch_size: 256
lr: 0.001                 # Adam
lr_schedule: cosine
min_lr_fraction: 0.02
weight_decay: 0.00001
loss_weights: [40, 40, 1, 1]   # w1..w4: P from S, M from S, M from P, P from P (the paper's ratio)
patience: 60
val_fraction: 0.1
seed: 0
style_epochs: 150         # the Siamese style metric, trained after the joint model
baseline: true            # also train the direct S -> M baseline for evaluation
workers: 4                # one GPU worker each (the gpu-train group)
use_gpu: true
threads_per_worker: 1
mlflow_uri: null          # null: sqlite next to a local store (or ./out when that is read-only)
mlflow_experiment: garment-shape-space
register: true
storage_path: s3://garment-datasets/train_runs
checkpoint_every: 1
eval_simulate: 0
