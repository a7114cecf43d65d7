# A long-lived RayCluster for dataset builds (KubeRay >= 1.4):
#   kubectl apply -f cluster/kuberay/raycluster.yaml
#   kubectl port-forward svc/garment-dataset-head-svc 8265:8265
#   ray job submit --address http://127.0.0.1:8265 --working-dir . --runtime-env cluster/runtime_env.yaml -- \
#       python -m workflows.build_dataset --config configs/paper.yaml
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: garment-dataset
spec:
  rayVersion: "2.61.0"
  enableInTreeAutoscaling: true
  authOptions:
    mode: token
  headGroupSpec:
    rayStartParams:
      num-cpus: "0"          # the driver lives here; no simulations on the head
      dashboard-host: "0.0.0.0"
    template:
      spec:
        containers:
          - name: ray-head
            image: ghcr.io/garment-ops/garment-ops:0.1.0
            resources:
              requests: {cpu: "2", memory: 8Gi}
              limits: {cpu: "2", memory: 8Gi}
            env:
              - {name: RAY_USAGE_STATS_ENABLED, value: "0"}
            envFrom:
              - secretRef: {name: garment-dataset-store}   # AWS_* for the s3:// store
            ports:
              - {containerPort: 6379, name: gcs}
              - {containerPort: 8265, name: dashboard}
              - {containerPort: 10001, name: client}
  workerGroupSpecs:
    - groupName: cpu-sim
      replicas: 4
      minReplicas: 0
      maxReplicas: 16
      rayStartParams: {}
      template:
        spec:
          containers:
            - name: ray-worker
              image: ghcr.io/garment-ops/garment-ops:0.1.0
              # one simulation per CPU; ~0.45 GB RSS each plus the raylet
              resources:
                requests: {cpu: "16", memory: 24Gi}
                limits: {cpu: "16", memory: 24Gi}
              env:
                - {name: RAY_USAGE_STATS_ENABLED, value: "0"}
                - {name: WARP_CACHE_PATH, value: /opt/warp-cache}
              envFrom:
                - secretRef: {name: garment-dataset-store}
