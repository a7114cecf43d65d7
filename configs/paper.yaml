# Paper scale: 8,000 samples per garment type (24,000 drapes) at the default resolution,
# three sketches per drape. Meant for a cluster (see cluster/ and README): the store on
# object storage and MLflow on a tracking server; override both with --store / --mlflow-uri.
name: paper
garment_types: [shirt, skirt, kimono]
samples_per_type: 8000
body: {mode: shape_space, scale: 1.0}
resolution: default
sketches_per_drape: 3
sketch_size: 224
test_fraction: 0.05
seed: 2018
store: s3://garment-datasets/paper-v1.zarr
storage_options: {}       # credentials come from the environment (AWS_* or the pod's role)
mlflow_uri: http://mlflow.mlflow.svc.cluster.local:5000
mlflow_experiment: garment-dataset
time_budget_s: 300
retry_gentler: true
drape: {}
max_task_retries: 3
workers: null
progress_interval_s: 60
