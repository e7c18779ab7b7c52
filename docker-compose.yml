# docker compose up: the web app and a worker sharing one data volume (annotations.db, runs, models).
services:
  api:
    build: .
    image: prepare-annotator
    command: ["prepare", "serve", "--no-worker", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      PREPARE_DATA_DIR: /data
      PREPARE_WORKER: "false"
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - prepare-data:/data
  worker:
    image: prepare-annotator
    depends_on:
      - api
    command: ["prepare", "worker"]
    environment:
      PREPARE_DATA_DIR: /data
    volumes:
      - prepare-data:/data

volumes:
  prepare-data:
