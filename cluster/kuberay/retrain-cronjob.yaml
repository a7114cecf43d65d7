# Nightly retraining: a Kubernetes CronJob that submits workflows.retrain to the long-lived
# RayCluster of cluster/kuberay/raycluster.yaml (service garment-head-svc). The job grows the
# store by 500 samples per type, trains, evaluates on the test split and moves the alias
# garment-<type>@production only to a version with a lower test error (sketch -> mesh);
# otherwise it tags why. Rollback: python -m workflows.retrain --mlflow-uri URI --promote TYPE=VERSION
# The plain cron line for a machine with the ray CLI (same effect):
#   0 2 * * *  ray job submit --address http://HEAD:8265 --working-dir /opt/garment-ops \
#     --runtime-env cluster/runtime_env.yaml -- python -m workflows.retrain \
#     --config configs/train/cluster.yaml --grow 500 --build-config configs/paper.yaml \
#     --store s3://garment-datasets/paper-v1.zarr --mlflow-uri http://mlflow.mlflow.svc.cluster.local:5000
apiVersion: batch/v1
kind: CronJob
metadata:
  name: garment-retrain-nightly
spec:
  schedule: "0 2 * * *"
  concurrencyPolicy: Forbid        # never two retrainings (or builds) on one store at once
  startingDeadlineSeconds: 3600
  jobTemplate:
    spec:
      backoffLimit: 1
      template:
        spec:
          restartPolicy: Never
          containers:
            - name: submit
              image: ghcr.io/garment-ops/garment-ops:0.1.0
              command: ["ray", "job", "submit", "--address", "http://garment-head-svc:8265",
                        "--submission-id", "retrain-$(date +%Y%m%d)", "--",
                        "python", "-m", "workflows.retrain", "--config", "/opt/garment-ops/configs/train/cluster.yaml",
                        "--grow", "500", "--build-config", "/opt/garment-ops/configs/paper.yaml",
                        "--store", "s3://garment-datasets/paper-v1.zarr",
                        "--mlflow-uri", "http://mlflow.mlflow.svc.cluster.local:5000"]
              envFrom:
                - secretRef: {name: garment-ray-token}
