# One paper-scale dataset build as a RayJob (KubeRay >= 1.4): it creates a RayCluster,
# runs the same entrypoint as `ray job submit`, and deletes the cluster when it ends.
#   kubectl apply -f cluster/kuberay/rayjob.yaml
#   kubectl logs -f job/garment-dataset-paper      # progress lines (samples, rate, ETA)
# Resubmitting after a failure continues the same store: finished samples are kept.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: garment-dataset-paper
spec:
  entrypoint: >-
    python -m workflows.build_dataset --config /opt/garment-ops/configs/paper.yaml
    --store s3://garment-datasets/paper-v1.zarr
    --mlflow-uri http://mlflow.mlflow.svc.cluster.local:5000
  # the image holds the installed code and the configs at /opt/garment-ops (cluster/Dockerfile)
  runtimeEnvYAML: |
    env_vars:
      RAY_USAGE_STATS_ENABLED: "0"
      MLFLOW_DISABLE_TELEMETRY: "true"
      WARP_CACHE_PATH: /opt/warp-cache
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  # a dead driver is resubmitted; the build resumes where the store stands
  backoffLimit: 3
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
      - groupName: cpu-sim
        replicas: 8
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
