# One build image for all three services; one small runtime image per
# service (select with --target). Build from the repository root:
#   docker build -f docker/Dockerfile --target concept-scoring -t taaco/concept-scoring .
FROM debian:bookworm AS build
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake pkg-config \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libabsl-dev libeigen3-dev libcurl4-openssl-dev libsqlite3-dev \
      nlohmann-json3-dev grpc-proto \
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
      taaco-health-probe taaco-grpc-call

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libabsl20220623 libsqlite3-0 libcurl4 ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /var/lib/taaco taaco \
 && mkdir -p /var/lib/taaco && chown taaco /var/lib/taaco
COPY --from=build /src/build-ship/bin/taaco-health-probe /src/build-ship/bin/taaco-grpc-call /usr/local/bin/
USER taaco
WORKDIR /var/lib/taaco
VOLUME ["/var/lib/taaco"]

FROM runtime AS concept-scoring
COPY --from=build /src/build-ship/bin/taaco-concept-scoring /usr/local/bin/
EXPOSE 50051
HEALTHCHECK --interval=10s --timeout=5s --retries=3 \
  CMD ["taaco-health-probe", "127.0.0.1:50051", "taaco.v1.ConceptScoring"]
ENTRYPOINT ["taaco-concept-scoring", "--listen=0.0.0.0:50051", "--db=/var/lib/taaco/concept_scoring.db"]

FROM runtime AS personalization
COPY --from=build /src/build-ship/bin/taaco-personalization /usr/local/bin/
EXPOSE 50052
HEALTHCHECK --interval=10s --timeout=5s --retries=3 \
  CMD ["taaco-health-probe", "127.0.0.1:50052", "taaco.v1.Personalization"]
ENTRYPOINT ["taaco-personalization", "--listen=0.0.0.0:50052", "--db=/var/lib/taaco/personalization.db"]

FROM runtime AS feedback-ingest
COPY --from=build /src/build-ship/bin/taaco-feedback-ingest /usr/local/bin/
EXPOSE 50053
HEALTHCHECK --interval=10s --timeout=5s --retries=3 \
  CMD ["taaco-health-probe", "127.0.0.1:50053", "taaco.v1.FeedbackIngest"]
ENTRYPOINT ["taaco-feedback-ingest", "--listen=0.0.0.0:50053", "--db=/var/lib/taaco/feedback_ingest.db"]
