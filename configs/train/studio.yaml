# The main job's training (garment studio): a quick model of each type on the studio dataset
# (configs/studio.yaml), enough to try the designers' UI; a model worth designing with needs a
# few hundred drapes per type (configs/laptop.yaml and configs/train/default.yaml).
name: studio
store: out/datasets/studio.zarr
garment_types: [shirt, skirt, kimono]
model:
  feature: hog
  latent_dim: 100
  n_pca: 200              # at most the number of training drapes - 1
  s2l_width: 256
  norm: none
  residual: true
epochs: 120
checkpoint_every: 40       # a Ray Train checkpoint costs more than an epoch on a dozen drapes
batch_size: 16
lr: 0.001
lr_schedule: cosine
patience: 0               # too few drapes for a validation part worth stopping on
val_fraction: 0.0
seed: 0
style_epochs: 60
baseline: false
workers: 1
use_gpu: false
threads_per_worker: 1
mlflow_uri: null          # sqlite next to the store: out/datasets/mlflow.db
mlflow_experiment: garment-shape-space
register: true
