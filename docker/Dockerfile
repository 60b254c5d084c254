# fracfit service image: `docker build -f docker/Dockerfile -t fracfit .` from the repository root,
# then `docker run -p 8080:8080 -v fracfit-data:/data fracfit` (SQLite in the volume; see
# compose.yaml for PostgreSQL with separate API and worker services).
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin fracfit

FROM debian:bookworm-slim
RUN useradd --system --home /data fracfit && mkdir -p /data && chown fracfit /data
COPY --from=build /src/target/release/fracfit /usr/local/bin/fracfit
COPY --from=build /src/examples /usr/share/fracfit/examples
USER fracfit
WORKDIR /data
EXPOSE 8080
# SIGTERM stops gracefully: running jobs go back to the queue in /data/fracfit.db.
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=30s --timeout=5s CMD ["fracfit", "healthcheck", "--url", "http://127.0.0.1:8080/healthz"]
ENTRYPOINT ["fracfit", "serve", "--listen", "0.0.0.0:8080", "--database", "/data/fracfit.db"]
