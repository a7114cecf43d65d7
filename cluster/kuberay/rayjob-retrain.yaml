# One retraining as a RayJob (creates its own cluster, deletes it after): grow the store,
# train, evaluate, promote only a better model (see workflows/retrain.py).
#   kubectl apply -f cluster/kuberay/rayjob-retrain.yaml
# For a nightly schedule against a long-lived cluster use cluster/kuberay/retrain-cronjob.yaml.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: garment-retrain
spec:
  entrypoint: >-
    python -m workflows.retrain --config /opt/garment-ops/configs/train/cluster.yaml
    --grow 500 --build-config /opt/garment-ops/configs/paper.yaml
    --store s3://garment-datasets/paper-v1.zarr
    --mlflow-uri http://mlflow.mlflow.svc.cluster.local:5000
  runtimeEnvYAML: |
    env_vars:
      RAY_USAGE_STATS_ENABLED: "0"
      MLFLOW_DISABLE_TELEMETRY: "true"
      WARP_CACHE_PATH: /opt/warp-cache
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  backoffLimit: 2
  rayClusterSpec:
    rayVersion: "2.61.0"
    enableInTreeAutoscaling: true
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
      - groupName: cpu-sim          # the 500 new drapes per type
        replicas: 4
        minReplicas: 0
        maxReplicas: 16
        rayStartParams: {}
        template:
          spec:
            containers:
              - name: ray-worker
                image: ghcr.io/garment-ops/garment-ops:0.1.0
                resources:
                  requests: {cpu: "16", memory: 24Gi}
                  limits: {cpu: "16", memory: 24Gi}
                env:
                  - {name: WARP_CACHE_PATH, value: /opt/warp-cache}
                envFrom:
                  - secretRef: {name: garment-dataset-store}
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
