# One image for both services of docker-compose.yml: the api and the worker.
FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 PREPARE_DATA_DIR=/data PREPARE_HOST=0.0.0.0
WORKDIR /app
COPY backend/pyproject.toml backend/pyproject.toml
COPY backend/prepare backend/prepare
COPY schema schema
COPY frontend frontend
COPY examples examples
RUN pip install --no-cache-dir -e backend
VOLUME /data
EXPOSE 8000
CMD ["prepare", "serve", "--no-worker"]
