# `docker compose -f docker/compose.yaml up --build` from the repository root.
services:
  fracfit:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "8080:8080"
    volumes:
      - fracfit-data:/data
    environment:
      RUST_LOG: info
    stop_grace_period: 60s
    restart: unless-stopped
volumes:
  fracfit-data:
