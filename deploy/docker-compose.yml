# The three TAACo services and the caregiver web app, TLS on every port,
# mutual TLS and service tokens between the services, their SQLite files on
# named volumes.
#
#   TAACO_CERT_GROUP=10001 bash scripts/dev-certs deploy/secrets
#   TAACO_DATA_DIR=/path/to/taaco-data docker-compose -f deploy/docker-compose.yml up
#
# scripts/dev-certs writes a development CA, the server certificate (valid
# for the service names below and 127.0.0.1), a client certificate per
# service and the key pair that signs tokens; group 10001 is the images'
# taaco group, so the containers can read the keys and nobody else can. A
# real deployment brings its own CA and signing key in the same file names
# (TAACO_SECRETS_DIR). The signing key reaches only the service-tokens job,
# which issues each service its own token (30 days; `docker-compose run
# --rm service-tokens` renews them, and the services re-read the files).
# Robots, caregiver apps and operators get tokens from taaco-admin:
#   taaco-admin token --key=deploy/secrets/auth/private.pem --role=robot \
#     --sub=robot-7 --users=alice --ttl=720h
# and call with the CA, e.g.
#   grpcurl -cacert deploy/secrets/ca.pem -H "authorization: Bearer $TOKEN" \
#     -d '{"user_id": "alice"}' 127.0.0.1:50052 taaco.v1.Personalization/GetModelInfo
# concept-scoring also requires a client certificate (-cert/-key).
#
# The dataset is mounted read-only: concept-scoring imports its GPT-4 ratings
# at start-up (idempotent) and feedback-ingest reads the factory vocabulary.
# An LLM is optional: set TAACO_LLM_BASE_URL (OpenAI-compatible, e.g. vLLM,
# llama.cpp or Ollama) and OPENAI_API_KEY; without it misses are estimated.
version: "3.8"

x-dataset: &dataset
  type: bind
  source: ${TAACO_DATA_DIR:-../../shared/taaco-data}
  target: /data
  read_only: true

# Prometheus metrics (plain HTTP, no personal data) on the compose network
# only, never published on the host; a scraper on that network finds them by
# these labels.
x-metrics-labels: &metrics-labels
  prometheus.io/scrape: "true"
  prometheus.io/port: "9464"
  prometheus.io/path: /metrics

x-service-tokens: &service-tokens
  type: volume
  source: service-tokens
  target: /run/taaco-tokens
  read_only: true

services:
  # Issues each calling service its token, then exits; the services start
  # once it has.
  service-tokens:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: runtime
    image: taaco/runtime:latest
    entrypoint: ["/bin/sh", "-ec"]
    command:
      - |
        for service in personalization feedback-ingest; do
          taaco-admin token --key=/run/secrets/auth_private_key --role=service \
            --sub="$$service" --ttl=720h > "/run/taaco-tokens/$$service.token.new"
          mv "/run/taaco-tokens/$$service.token.new" "/run/taaco-tokens/$$service.token"
        done
    secrets:
      - auth_private_key
    volumes:
      - service-tokens:/run/taaco-tokens
    restart: "no"

  concept-scoring:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: concept-scoring
    image: taaco/concept-scoring:latest
    command:
      - --import_scores=/data/concept_scores
      - --llm_base_url=${TAACO_LLM_BASE_URL:-}
      - --llm_model=${TAACO_LLM_MODEL:-gpt-4o-mini}
      - --embed_base_url=${TAACO_EMBED_BASE_URL:-}
      - --metrics_listen=0.0.0.0:9464
      # Only the other services and operators call it: every caller shows a
      # certificate of the CA, and a token.
      - --tls_cert=/run/secrets/server_cert
      - --tls_key=/run/secrets/server_key
      - --tls_client_ca=/run/secrets/ca
      - --tls_client_auth=require
      - --auth_public_key=/run/secrets/auth_public_key
      - --log_pseudonym_key_file=/run/secrets/log_pseudonym_key
    environment:
      OPENAI_API_KEY: ${OPENAI_API_KEY:-}
    secrets:
      - ca
      - server_cert
      - server_key
      - auth_public_key
      - log_pseudonym_key
      # For its own health probe, which must pass the mutual TLS check.
      - concept_scoring_cert
      - concept_scoring_key
    volumes:
      - concept-scoring-db:/var/lib/taaco
      - *dataset
    ports:
      - "127.0.0.1:50051:50051"
    expose:
      - "9464"
    labels: *metrics-labels
    healthcheck:
      test: ["CMD", "taaco-health-probe", "--tls_ca=/run/secrets/ca",
             "--tls_client_cert=/run/secrets/concept_scoring_cert",
             "--tls_client_key=/run/secrets/concept_scoring_key",
             "127.0.0.1:50051", "taaco.v1.ConceptScoring"]
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 20s
    restart: unless-stopped

  personalization:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: personalization
    image: taaco/personalization:latest
    command:
      - --scoring_addr=concept-scoring:50051
      - --feedback_addr=feedback-ingest:50053
      - --metrics_listen=0.0.0.0:9464
      # Robots call with a token only; feedback-ingest's service token is
      # accepted only with its client certificate.
      - --tls_cert=/run/secrets/server_cert
      - --tls_key=/run/secrets/server_key
      - --tls_client_ca=/run/secrets/ca
      - --tls_client_auth=optional
      - --auth_public_key=/run/secrets/auth_public_key
      - --log_pseudonym_key_file=/run/secrets/log_pseudonym_key
      # Its own calls to concept-scoring and feedback-ingest.
      - --tls_ca=/run/secrets/ca
      - --tls_client_cert=/run/secrets/personalization_cert
      - --tls_client_key=/run/secrets/personalization_key
      - --auth_token_file=/run/taaco-tokens/personalization.token
    secrets:
      - ca
      - server_cert
      - server_key
      - auth_public_key
      - log_pseudonym_key
      - personalization_cert
      - personalization_key
    volumes:
      - personalization-db:/var/lib/taaco
      - *service-tokens
    ports:
      - "127.0.0.1:50052:50052"
    expose:
      - "9464"
    labels: *metrics-labels
    depends_on:
      service-tokens:
        condition: service_completed_successfully
      concept-scoring:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "taaco-health-probe", "--tls_ca=/run/secrets/ca",
             "127.0.0.1:50052", "taaco.v1.Personalization"]
      interval: 10s
      timeout: 5s
      retries: 5
    restart: unless-stopped

  feedback-ingest:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: feedback-ingest
    image: taaco/feedback-ingest:latest
    command:
      - --personalization_addr=personalization:50052
      - --data_dir=/data
      - --metrics_listen=0.0.0.0:9464
      # Caregiver apps call with a token only; personalization's service
      # token is accepted only with its client certificate.
      - --tls_cert=/run/secrets/server_cert
      - --tls_key=/run/secrets/server_key
      - --tls_client_ca=/run/secrets/ca
      - --tls_client_auth=optional
      - --auth_public_key=/run/secrets/auth_public_key
      - --log_pseudonym_key_file=/run/secrets/log_pseudonym_key
      # Its own calls to personalization (retraining, DeleteModel).
      - --tls_ca=/run/secrets/ca
      - --tls_client_cert=/run/secrets/feedback_ingest_cert
      - --tls_client_key=/run/secrets/feedback_ingest_key
      - --auth_token_file=/run/taaco-tokens/feedback-ingest.token
    secrets:
      - ca
      - server_cert
      - server_key
      - auth_public_key
      - log_pseudonym_key
      - feedback_ingest_cert
      - feedback_ingest_key
    volumes:
      - feedback-ingest-db:/var/lib/taaco
      - *dataset
      - *service-tokens
    ports:
      - "127.0.0.1:50053:50053"
    expose:
      - "9464"
    labels: *metrics-labels
    depends_on:
      service-tokens:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD", "taaco-health-probe", "--tls_ca=/run/secrets/ca",
             "127.0.0.1:50053", "taaco.v1.FeedbackIngest"]
      interval: 10s
      timeout: 5s
      retries: 5
    restart: unless-stopped

  # The caregiver app at https://127.0.0.1:8443/: it holds no identity of
  # its own (no client certificate, no token) and forwards each call with
  # the signed-in caregiver's token.
  caregiver-web:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: caregiver-web
    image: taaco/caregiver-web:latest
    command:
      - --personalization_addr=personalization:50052
      - --feedback_addr=feedback-ingest:50053
      - --tls_cert=/run/secrets/server_cert
      - --tls_key=/run/secrets/server_key
      - --tls_ca=/run/secrets/ca
    secrets:
      - ca
      - server_cert
      - server_key
    ports:
      - "127.0.0.1:8443:8443"
    depends_on:
      personalization:
        condition: service_healthy
      feedback-ingest:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "taaco-health-probe", "--tls_ca=/run/secrets/ca",
             "https://127.0.0.1:8443/healthz"]
      interval: 10s
      timeout: 5s
      retries: 5
    restart: unless-stopped

# Files scripts/dev-certs writes. Compose (without swarm) bind-mounts them
# read-only with their host owner and mode, hence TAACO_CERT_GROUP=10001.
secrets:
  ca:
    file: ${TAACO_SECRETS_DIR:-./secrets}/ca.pem
  server_cert:
    file: ${TAACO_SECRETS_DIR:-./secrets}/server.pem
  server_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/server.key
  auth_public_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/auth/public.pem
  auth_private_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/auth/private.pem
  log_pseudonym_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/auth/log-pseudonym.key
  concept_scoring_cert:
    file: ${TAACO_SECRETS_DIR:-./secrets}/concept-scoring.pem
  concept_scoring_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/concept-scoring.key
  personalization_cert:
    file: ${TAACO_SECRETS_DIR:-./secrets}/personalization.pem
  personalization_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/personalization.key
  feedback_ingest_cert:
    file: ${TAACO_SECRETS_DIR:-./secrets}/feedback-ingest.pem
  feedback_ingest_key:
    file: ${TAACO_SECRETS_DIR:-./secrets}/feedback-ingest.key

volumes:
  concept-scoring-db:
  personalization-db:
  feedback-ingest-db:
  service-tokens:
