# docker compose up: the web app and a worker sharing one data volume (annotations.db, runs, models).
# docker compose --profile dask up: also a Dask scheduler and two Dask worker processes; the
# worker's training fits then run on them (PREPARE_DASK_ADDRESS). Without the profile the
# scheduler's name does not resolve and the worker trains locally (PREPARE_DASK_FALLBACK).
# More Dask workers: docker compose --profile dask up --scale dask-worker=3
services:
  api:
    build: .
    image: prepare-annotator
    command: ["prepare", "serve", "--no-worker", "--host", "0.0.0.0", "--port", "8000"]
    restart: unless-stopped  # a process that dies comes back; its jobs are recovered
    environment:
      PREPARE_DATA_DIR: /data
      PREPARE_WORKER: "false"
      # the names browsers use for the app: the port is published on this host's loopback
      # only; add the host's own name when you publish it on the network
      PREPARE_ALLOWED_HOSTS: "localhost:8000,127.0.0.1:8000"
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - prepare-data:/data
  worker:
    image: prepare-annotator
    depends_on:
      - api
    command: ["prepare", "worker", "--supervised"]
    restart: unless-stopped
    environment:
      PREPARE_DATA_DIR: /data
      PREPARE_DASK_ADDRESS: tcp://dask-scheduler:8786
      PREPARE_DASK_FALLBACK: "true"
    volumes:
      - prepare-data:/data
  dask-scheduler:
    image: prepare-annotator
    profiles: ["dask"]
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--no-dashboard"]
  dask-worker:
    image: prepare-annotator
    profiles: ["dask"]
    depends_on:
      - dask-scheduler
    # one thread per process: the fits are CPU-bound numpy/scikit-learn, which hold the GIL
    command: ["dask", "worker", "tcp://dask-scheduler:8786", "--nworkers", "2",
              "--nthreads", "1", "--no-dashboard"]

volumes:
  prepare-data:
