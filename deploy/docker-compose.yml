# The three TAACo services with their SQLite files on named volumes.
#   TAACO_DATA_DIR=/path/to/taaco-data docker-compose -f deploy/docker-compose.yml up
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

services:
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
    environment:
      OPENAI_API_KEY: ${OPENAI_API_KEY:-}
    volumes:
      - concept-scoring-db:/var/lib/taaco
      - *dataset
    ports:
      - "127.0.0.1:50051:50051"
    healthcheck:
      test: ["CMD", "taaco-health-probe", "127.0.0.1:50051", "taaco.v1.ConceptScoring"]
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
    volumes:
      - personalization-db:/var/lib/taaco
    ports:
      - "127.0.0.1:50052:50052"
    depends_on:
      concept-scoring:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "taaco-health-probe", "127.0.0.1:50052", "taaco.v1.Personalization"]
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
    volumes:
      - feedback-ingest-db:/var/lib/taaco
      - *dataset
    ports:
      - "127.0.0.1:50053:50053"
    healthcheck:
      test: ["CMD", "taaco-health-probe", "127.0.0.1:50053", "taaco.v1.FeedbackIngest"]
      interval: 10s
      timeout: 5s
      retries: 5
    restart: unless-stopped

volumes:
  concept-scoring-db:
  personalization-db:
  feedback-ingest-db:
