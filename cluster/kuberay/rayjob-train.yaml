# Train the shared shape space as a RayJob (KubeRay >= 1.4): one model per garment type,
# DDP over the GPU worker group, registered in MLflow as garment-<type> (alias candidate).
#   kubectl apply -f cluster/kuberay/rayjob-train.yaml
#   kubectl logs -f job/garment-train                 # epoch, losses and ETA per type
# A failed driver is resubmitted (backoffLimit) and resumes from the last Ray Train
# checkpoint in storage_path: keep the same config and store.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: garment-train
spec:
  entrypoint: >-
    python -m workflows.train --config /opt/garment-ops/configs/train/cluster.yaml
    --store s3://garment-datasets/paper-v1.zarr
    --mlflow-uri http://mlflow.mlflow.svc.cluster.local:5000
  runtimeEnvYAML: |
    env_vars:
      RAY_USAGE_STATS_ENABLED: "0"
      MLFLOW_DISABLE_TELEMETRY: "true"
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  backoffLimit: 3
  rayClusterSpec:
    rayVersion: "2.61.0"
    authOptions:
      mode: token
    headGroupSpec:
      rayStartParams:
        num-cpus: "0"
        dashboard-host: "0.0.0.0"
      template:
        spec:
          containers:
            - name: ray-head
              image: ghcr.io/garment-ops/garment-ops:0.1.0
              resources:
                requests: {cpu: "2", memory: 8Gi}
                limits: {cpu: "2", memory: 8Gi}
              envFrom:
                - secretRef: {name: garment-dataset-store}
    workerGroupSpecs:
      # one GPU per Ray Train worker (configs/train/cluster.yaml: workers 4, use_gpu true)
      - groupName: gpu-train
        replicas: 4
        minReplicas: 0
        maxReplicas: 4
        rayStartParams: {}
        template:
          spec:
            containers:
              - name: ray-worker
                image: ghcr.io/garment-ops/garment-ops:0.1.0
                resources:
                  requests: {cpu: "8", memory: 32Gi, nvidia.com/gpu: "1"}
                  limits: {cpu: "8", memory: 32Gi, nvidia.com/gpu: "1"}
                envFrom:
                  - secretRef: {name: garment-dataset-store}
            tolerations:
              - {key: nvidia.com/gpu, operator: Exists, effect: NoSchedule}
