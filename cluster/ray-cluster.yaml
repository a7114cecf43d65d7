# Ray cluster launcher (AWS) for dataset builds: `ray up cluster/ray-cluster.yaml`.
# The head runs the driver (GCS, dashboard, the build's driver loop) and no simulations
# (CPU: 0); the cpu_sim pool runs one cloth simulation per vCPU. Code reaches the cluster
# through `ray job submit --working-dir .` (see README "Dataset builds on a cluster").
cluster_name: garment-dataset
max_workers: 16
idle_timeout_minutes: 10
upscaling_speed: 2.0

provider:
  type: aws
  region: eu-west-1
  cache_stopped_nodes: false

auth:
  ssh_user: ubuntu

# Ray 2.61 uses token authentication: generate the token once on the machine you launch
# from (`ray get-auth-token --generate`); file_mounts copy it to every node, and
# `ray job submit` from this machine picks it up.
file_mounts:
  "~/.ray/auth_token": "~/.ray/auth_token"

docker:
  # built from cluster/Dockerfile: the project, its extras and a warm Warp kernel cache
  image: ghcr.io/garment-ops/garment-ops:0.1.0
  container_name: garment
  pull_before_run: true
  run_options: ["--ulimit nofile=65536:65536"]

available_node_types:
  head:
    resources: {"CPU": 0}
    node_config:
      InstanceType: m7i.xlarge
      BlockDeviceMappings:
        - DeviceName: /dev/sda1
          Ebs: {VolumeSize: 100}
  cpu_sim:
    # 32 vCPUs, 64 GiB: 32 simulations of ~0.45 GB RSS each, with room for the sketch renderer
    min_workers: 0
    max_workers: 16
    resources: {}
    node_config:
      InstanceType: c7i.8xlarge
      InstanceMarketOptions: {MarketType: spot}   # a lost node only means retried samples
      BlockDeviceMappings:
        - DeviceName: /dev/sda1
          Ebs: {VolumeSize: 60}

head_node_type: head

setup_commands: []   # everything is in the image

head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --dashboard-host=0.0.0.0 --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats

worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats
