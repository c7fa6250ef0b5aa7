# SimKnoT on PostgreSQL, Redis and MinIO (S3): the same code as `simknot serve`, other URLs.
#
#   cp .env.example .env          # set the two tokens (any long random strings)
#   docker compose up --build     # or: docker-compose up --build
#   docker compose up --scale worker=4    # more workers: alignments and jobs run in parallel
#
# Users talk to http://localhost:8000 with SIMKNOT_API_TOKEN; workers use SIMKNOT_WORKER_TOKEN.

x-simknot: &simknot
  image: simknot:latest
  build: .
  environment: &simknot-env
    SIMKNOT_DATABASE_URL: postgresql+psycopg://simknot:simknot@postgres:5432/simknot
    SIMKNOT_BROKER_URL: redis://redis:6379/0
    SIMKNOT_ARTIFACT_URL: s3://simknot/artifacts
    SIMKNOT_S3_ENDPOINT_URL: http://minio:9000
    AWS_ACCESS_KEY_ID: ${MINIO_ROOT_USER:-simknot}
    AWS_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:-simknot-secret}
    AWS_DEFAULT_REGION: us-east-1
    SIMKNOT_API_TOKEN: ${SIMKNOT_API_TOKEN:?set SIMKNOT_API_TOKEN in .env}
    SIMKNOT_WORKER_TOKEN: ${SIMKNOT_WORKER_TOKEN:?set SIMKNOT_WORKER_TOKEN in .env}
    SIMKNOT_MIGRATE_ON_START: "false"   # the one-shot `migrate` service does it
    SIMKNOT_API_URL: http://api:8000
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: simknot
      POSTGRES_PASSWORD: simknot
      POSTGRES_DB: simknot
    volumes: [postgres-data:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U simknot -d simknot"]
      interval: 5s
      timeout: 5s
      retries: 20

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes: [redis-data:/data]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 20

  minio:
    image: minio/minio:latest
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-simknot}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:-simknot-secret}
    volumes: [minio-data:/data]
    ports: ["9001:9001"]
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 5s
      retries: 20

  buckets:   # one-shot: the artifact bucket
    image: minio/mc:latest
    depends_on:
      minio: {condition: service_healthy}
    entrypoint: ["/bin/sh", "-c"]
    command:
      - mc alias set local http://minio:9000 "$${MINIO_ROOT_USER:-simknot}" "$${MINIO_ROOT_PASSWORD:-simknot-secret}"
        && mc mb --ignore-existing local/simknot
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-simknot}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:-simknot-secret}
    restart: "no"

  migrate:   # one-shot: alembic upgrade head
    <<: *simknot
    command: ["simknot", "migrate"]
    depends_on:
      postgres: {condition: service_healthy}
    restart: "no"

  api:
    <<: *simknot
    command: ["simknot", "api", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    ports: ["8000:8000"]
    depends_on:
      migrate: {condition: service_completed_successfully}
      buckets: {condition: service_completed_successfully}
      redis: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz')"]
      interval: 5s
      timeout: 5s
      retries: 30

  worker:    # scale me: docker compose up --scale worker=4
    <<: *simknot
    command: ["simknot", "worker", "--concurrency", "1"]
    depends_on:
      api: {condition: service_healthy}

volumes:
  postgres-data:
  redis-data:
  minio-data:
