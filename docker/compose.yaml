# fracfit on one host in the shape of many machines: PostgreSQL, an API process and a
# scalable worker service, from the repository root:
#   docker compose -f docker/compose.yaml up --build --scale worker=4
#   docker compose -f docker/compose.yaml run --rm api token create --name lab
# The API listens on :8080; workers have no HTTP but their health port. Every fracfit
# process reads the store from FRACFIT_DATABASE_URL.
x-fracfit: &fracfit
  build:
    context: ..
    dockerfile: docker/Dockerfile
  entrypoint: ["fracfit"]
  environment:
    RUST_LOG: info
    FRACFIT_DATABASE_URL: postgres://fracfit:fracfit@postgres:5432/fracfit
  depends_on:
    postgres:
      condition: service_healthy
  # SIGTERM: running jobs stop at their next forward run and go back to the queue.
  stop_grace_period: 60s
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: fracfit
      POSTGRES_PASSWORD: fracfit
      POSTGRES_DB: fracfit
    volumes:
      - fracfit-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "fracfit", "-d", "fracfit"]
      interval: 5s
      timeout: 5s
      retries: 20
    restart: unless-stopped

  api:
    <<: *fracfit
    command: ["serve", "--workers", "0", "--addr", "0.0.0.0:8080"]
    ports:
      - "8080:8080"

  worker:
    <<: *fracfit
    command: ["worker", "--health", "0.0.0.0:9090"]
    healthcheck:
      test: ["CMD", "fracfit", "healthcheck", "--url", "http://127.0.0.1:9090/healthz"]
      interval: 30s
      timeout: 5s

volumes:
  fracfit-pg:
