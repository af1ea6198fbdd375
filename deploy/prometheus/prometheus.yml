# A Prometheus configuration for the docker-compose deployment: the three
# services' metrics ports on the compose network, as job "taaco", and the
# alerting rules beside this file. On Kubernetes, scrape the pods by their
# prometheus.io/* annotations into job "taaco" instead.
global:
  scrape_interval: 15s
  evaluation_interval: 30s
rule_files:
  - alerts.yml
scrape_configs:
  - job_name: taaco
    static_configs:
      - targets:
          - concept-scoring:9464
          - personalization:9464
          - feedback-ingest:9464
