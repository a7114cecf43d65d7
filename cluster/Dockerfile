# Image of the dataset-build cluster (head and cpu_sim workers alike).
#   docker build -f cluster/Dockerfile -t ghcr.io/garment-ops/garment-ops:0.1.0 .
FROM rayproject/ray:2.61.0-py311-cpu

WORKDIR /opt/garment-ops
COPY pyproject.toml README.md ./
COPY garment_ops ./garment_ops
COPY workflows ./workflows
COPY configs ./configs
# the project with the simulator, the sketcher and the workflow stack; s3fs for s3:// stores
RUN pip install --no-cache-dir ".[drape,sketch,workflow,learn]" "s3fs>=2024.6"
# compile Warp's kernels once into the image, so a fresh worker is warm in seconds; Warp's
# cache key includes -march=native, so build on the workers' CPU family (else each worker
# process compiles once, ~20-40 s, on its first sample)
ENV WARP_CACHE_PATH=/opt/warp-cache
RUN python -c "from garment_ops.drape import Draper; Draper().warm_up()"
WORKDIR /home/ray
