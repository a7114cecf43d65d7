# Image of the clusters: dataset builds, training, and the designers' service (head and workers alike).
#   docker build -f cluster/Dockerfile -t ghcr.io/garment-ops/garment-ops:0.1.0 .
# the designers' web UI, built once with the locked npm packages
FROM node:20-slim AS ui
WORKDIR /ui
COPY dashboards/web/package.json dashboards/web/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY dashboards/web ./
RUN npm run build

FROM rayproject/ray:2.61.0-py311-cpu

WORKDIR /opt/garment-ops
COPY pyproject.toml README.md ./
COPY garment_ops ./garment_ops
COPY workflows ./workflows
COPY configs ./configs
# the project with the simulator, the sketcher and the workflow stack; s3fs for s3:// stores
RUN pip install --no-cache-dir ".[drape,sketch,workflow,learn,serve]" "s3fs>=2024.6"
COPY --from=ui /ui/dist ./dashboards/web/dist
ENV GARMENT_UI_DIR=/opt/garment-ops/dashboards/web/dist
# compile Warp's kernels once into the image, so a fresh worker is warm in seconds; Warp's
# cache key includes -march=native, so build on the workers' CPU family (else each worker
# process compiles once, ~20-40 s, on its first sample)
ENV WARP_CACHE_PATH=/opt/warp-cache
RUN python -c "from garment_ops.drape import Draper; Draper().warm_up()"
WORKDIR /home/ray
