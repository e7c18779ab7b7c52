# One image for every service of docker-compose.yml: the api, the worker and (profile dask)
# the Dask scheduler and workers.
# Stage 1 builds the frontend's vendored libraries (npm ci from the committed lock file).
FROM node:20-slim AS frontend
WORKDIR /frontend
COPY frontend/package.json frontend/package-lock.json frontend/.npmrc frontend/build.mjs ./
RUN npm ci --omit=dev --no-audit --no-fund && npm run build

FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 PREPARE_DATA_DIR=/data PREPARE_HOST=0.0.0.0
WORKDIR /app
COPY backend/pyproject.toml backend/pyproject.toml
COPY backend/prepare backend/prepare
COPY schema schema
COPY frontend frontend
COPY --from=frontend /frontend/vendor frontend/vendor
COPY examples examples
# the dask extra: the same image runs the Dask scheduler and workers of the dask profile
RUN pip install --no-cache-dir -e "backend[dask]"
VOLUME /data
EXPOSE 8000
CMD ["prepare", "serve", "--no-worker"]
