# One image for both services of docker-compose.yml: the api and the worker.
# Stage 1 builds the frontend's vendored libraries (npm ci from the committed lock file).
FROM node:20-slim AS frontend
WORKDIR /frontend
COPY frontend/package.json frontend/package-lock.json frontend/build.mjs ./
RUN npm ci --no-audit --no-fund && npm run build

FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 PREPARE_DATA_DIR=/data PREPARE_HOST=0.0.0.0
WORKDIR /app
COPY backend/pyproject.toml backend/pyproject.toml
COPY backend/prepare backend/prepare
COPY schema schema
COPY frontend frontend
COPY --from=frontend /frontend/vendor frontend/vendor
COPY examples examples
RUN pip install --no-cache-dir -e backend
VOLUME /data
EXPOSE 8000
CMD ["prepare", "serve", "--no-worker"]
