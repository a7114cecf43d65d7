# The designers' service on Kubernetes (KubeRay >= 1.4): a RayService running cluster/serve.yaml's
# application with the production models of the MLflow registry; KubeRay upgrades it without
# downtime when serveConfigV2 or the image changes.
#   kubectl apply -f cluster/kuberay/rayservice.yaml
#   kubectl port-forward svc/garment-serve-serve-svc 8000      # then open http://127.0.0.1:8000/
apiVersion: ray.io/v1
kind: RayService
metadata:
  name: garment-serve
spec:
  serviceUnhealthySecondThreshold: 900
  deploymentUnhealthySecondThreshold: 300
  serveConfigV2: |
    proxy_location: EveryNode
    http_options: {host: 0.0.0.0, port: 8000, request_timeout_s: 120}
    applications:
      - name: garment
        route_prefix: /
        import_path: workflows.serve:build_app
        runtime_env:
          env_vars: {MLFLOW_DISABLE_TELEMETRY: "true", RAY_USAGE_STATS_ENABLED: "0"}
        args:
          mlflow_uri: http://mlflow.mlflow.svc.cluster.local:5000
          alias: production
          reload_interval_s: 30
          max_simulations: 4
          num_replicas: auto
          replica_cpus: 1
          max_ongoing_requests: 16
  rayClusterConfig:
    rayVersion: "2.61.0"
    headGroupSpec:
      rayStartParams:
        num-cpus: "0"
        dashboard-host: "0.0.0.0"
      template:
        spec:
          containers:
            - name: ray-head
              image: ghcr.io/garment-ops/garment-ops:0.1.0
              env:  # workflows/serve/proxy.py NODE_ENV: a request whose replica died gets a 503 saying so;
                    # the proxy reaches the replicas over gRPC (less CPU per request than an actor call)
                - {name: RAY_SERVE_HTTP_PROXY_CALLBACK_IMPORT_PATH, value: "workflows.serve.proxy:middlewares"}
                - {name: RAY_SERVE_PROXY_USE_GRPC, value: "1"}
              ports:
                - {containerPort: 8000, name: serve}
                - {containerPort: 8265, name: dashboard}
              resources:
                requests: {cpu: "2", memory: 4Gi}
                limits: {cpu: "2", memory: 4Gi}
    workerGroupSpecs:
      # CPU replicas answer queries (a few ms each); the same nodes run the simulation hand-off
      - groupName: cpu-serve
        replicas: 2
        minReplicas: 1
        maxReplicas: 6
        rayStartParams: {}
        template:
          spec:
            containers:
              - name: ray-worker
                image: ghcr.io/garment-ops/garment-ops:0.1.0
                env:
                  - {name: RAY_SERVE_HTTP_PROXY_CALLBACK_IMPORT_PATH, value: "workflows.serve.proxy:middlewares"}
                  - {name: RAY_SERVE_PROXY_USE_GRPC, value: "1"}
                resources:
                  requests: {cpu: "4", memory: 8Gi}
                  limits: {cpu: "4", memory: 8Gi}
