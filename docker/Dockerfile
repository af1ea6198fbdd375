# One build image for all three services and the caregiver app; one small
# runtime image per service (select with --target). Build from the repository root:
#   docker build -f docker/Dockerfile --target concept-scoring -t taaco/concept-scoring .
# The images listen on 0.0.0.0, so a service refuses to start until it is
# given TLS and token flags (deploy/docker-compose.yml passes them). Health
# checks live in the compose file: only it knows the certificates a probe
# needs.
FROM debian:bookworm AS build
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake pkg-config \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libabsl-dev libeigen3-dev libcurl4-openssl-dev libsqlite3-dev \
      nlohmann-json3-dev grpc-proto libssl-dev libjwt-dev prometheus-cpp-dev libpq-dev \
      libstemmer-dev libzstd-dev libcpp-httplib-dev wordnet-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY CMakeLists.txt CMakePresets.json ./
COPY proto proto
COPY common common
COPY services services
COPY tools tools
# The "ship" preset: the configuration CI builds and tests (its "release"
# preset adds only the tests and benchmarks). Portable binaries that pick
# the CPU's fastest kernels at run time, so the image runs on any x86-64.
RUN cmake --preset ship \
 && cmake --build build-ship -j"$(nproc)" --target \
      taaco-concept-scoring taaco-personalization taaco-feedback-ingest \
      taaco-caregiver-web taaco-health-probe taaco-grpc-call taaco-admin

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libabsl20220623 libsqlite3-0 libcurl4 ca-certificates \
      libssl3 libjwt0 libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libpq5 \
      libstemmer0d libzstd1 libcpp-httplib0.11 \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 taaco \
 && useradd --system --uid 10001 --gid 10001 --home-dir /var/lib/taaco taaco \
 && mkdir -p /var/lib/taaco /run/taaco-tokens \
 && chown taaco:taaco /var/lib/taaco /run/taaco-tokens \
 && chmod 700 /var/lib/taaco
# taaco-admin issues the services' own tokens (deploy/docker-compose.yml's
# service-tokens job); the probe is what health checks run.
COPY --from=build /src/build-ship/bin/taaco-health-probe /src/build-ship/bin/taaco-grpc-call /src/build-ship/bin/taaco-admin /usr/local/bin/
USER taaco
WORKDIR /var/lib/taaco
VOLUME ["/var/lib/taaco"]

FROM runtime AS concept-scoring
COPY --from=build /src/build-ship/bin/taaco-concept-scoring /usr/local/bin/
EXPOSE 50051
ENTRYPOINT ["taaco-concept-scoring", "--listen=0.0.0.0:50051", "--db=/var/lib/taaco/concept_scoring.db"]

FROM runtime AS personalization
COPY --from=build /src/build-ship/bin/taaco-personalization /usr/local/bin/
EXPOSE 50052
ENTRYPOINT ["taaco-personalization", "--listen=0.0.0.0:50052", "--db=/var/lib/taaco/personalization.db"]

FROM runtime AS feedback-ingest
COPY --from=build /src/build-ship/bin/taaco-feedback-ingest /usr/local/bin/
EXPOSE 50053
ENTRYPOINT ["taaco-feedback-ingest", "--listen=0.0.0.0:50053", "--db=/var/lib/taaco/feedback_ingest.db"]

# The caregiver app keeps no data: it forwards each call, with the
# caregiver's own token, to personalization and feedback-ingest.
FROM runtime AS caregiver-web
COPY --from=build /src/build-ship/bin/taaco-caregiver-web /usr/local/bin/
EXPOSE 8443
ENTRYPOINT ["taaco-caregiver-web", "--listen=0.0.0.0:8443"]
