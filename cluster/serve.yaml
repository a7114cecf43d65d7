# The designers' service as a Serve config: `serve deploy cluster/serve.yaml` on a running Ray
# cluster (the image in cluster/Dockerfile has the code, the `serve` extra and the built UI).
# Models come from the MLflow registry alias `production`; each replica checks the alias every
# reload_interval_s and swaps a moved model in without dropping requests.
#   serve deploy cluster/serve.yaml --address http://RAY_HEAD:8265
#   serve status
proxy_location: EveryNode
http_options:
  host: 0.0.0.0            # inside the cluster network; `garment serve` binds 127.0.0.1
  port: 8000
  request_timeout_s: 120
applications:
  - name: garment
    route_prefix: /
    import_path: workflows.serve:build_app
    runtime_env:
      env_vars:
        MLFLOW_DISABLE_TELEMETRY: "true"
        RAY_USAGE_STATS_ENABLED: "0"
    args:
      mlflow_uri: http://mlflow.mlflow.svc.cluster.local:5000
      alias: production
      reload_interval_s: 30
      max_upload_bytes: 8388608       # 8 MiB
      max_upload_pixels: 16777216     # 4096 x 4096
      max_simulations: 4              # Newton hand-off tasks at once (1 CPU each)
      num_replicas: auto              # 1..4 replicas at 4 ongoing requests each
      replica_cpus: 1
      max_ongoing_requests: 16
