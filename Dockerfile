# syntax=docker/dockerfile:1
# Multi-stage build of the auvswarm server. The runtime image has no shell and no curl:
# the HEALTHCHECK runs the binary's own `healthcheck` subcommand.

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# The whole package (Cargo.lock included): manifests name bench and test targets, so
# cargo needs their files to read the package even when building the binary alone.
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin auvswarm \
    && cp target/release/auvswarm /usr/local/bin/auvswarm \
    && mkdir -p /data

FROM gcr.io/distroless/cc-debian12:nonroot
COPY --from=build /usr/local/bin/auvswarm /usr/local/bin/auvswarm
# The store (sessions, their journal and results): a volume owned by the user that runs
# the server, so a fresh named volume is writable and survives the container.
COPY --from=build --chown=65532:65532 /data /data
# Inside a container the server must listen on every interface; the healthcheck reads the
# same variable and probes loopback.
ENV AUVSWARM_ADDR=0.0.0.0:8080 \
    AUVSWARM_LOG_FORMAT=json \
    AUVSWARM_DATA_DIR=/data
# distroless's `nonroot` user, numerically so any runtime can resolve it.
USER 65532:65532
VOLUME ["/data"]
EXPOSE 8080
HEALTHCHECK --interval=15s --timeout=5s --start-period=5s --retries=3 \
    CMD ["/usr/local/bin/auvswarm", "healthcheck"]
ENTRYPOINT ["/usr/local/bin/auvswarm"]
CMD ["serve"]
