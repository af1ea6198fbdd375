# Alerting rules for a TAACo deployment (Prometheus 2.x). Every service's
# metrics are scraped as job "taaco" (prometheus.yml beside this file);
# docs/operations.md, "Alerts", says what each one means and what to do.
groups:
  - name: taaco
    rules:
      - alert: TaacoServiceDown
        expr: up{job="taaco"} == 0
        for: 2m
        labels:
          severity: page
        annotations:
          summary: "{{ $labels.instance }} does not answer scrapes"
          description: >-
            Robots cannot get answers, or feedback cannot be stored, while a
            service is down. Check its process or pod and its last log lines.

      - alert: TaacoStorageNotWritable
        expr: taaco_storage_writable == 0
        for: 1m
        labels:
          severity: page
        annotations:
          summary: "{{ $labels.service }} cannot write to its storage"
          description: >-
            Writes fail in the storage engine (full disk, I/O errors, lost
            PostgreSQL server); feedback is refused with UNAVAILABLE and
            nothing is acknowledged. Free space or restore the database;
            the service recovers at its next successful write.

      - alert: TaacoRetrainBacklogGrowing
        expr: taaco_outbox_pending > 50 and deriv(taaco_outbox_pending[15m]) > 0
        for: 15m
        labels:
          severity: ticket
        annotations:
          summary: "{{ $value }} users wait for a retrain, and more every minute"
          description: >-
            Feedback-ingest cannot get models retrained as fast as feedback
            arrives, or personalization is unreachable: people's corrections
            are stored but not yet learned. Check personalization's health
            and its training failures; add personalization replicas.

      - alert: TaacoTrainingsFailing
        expr: >-
          sum by (instance) (rate(taaco_trainings_total{result="failed"}[15m]))
          / sum by (instance) (rate(taaco_trainings_total[15m])) > 0.1
        for: 15m
        labels:
          severity: ticket
        annotations:
          summary: "More than 10 % of trainings fail on {{ $labels.instance }}"
          description: >-
            Users keep their previous model while their trainings fail. The
            log event "retrain_failed" (feedback-ingest) and
            "training_failed" (personalization) say why; usually
            concept-scoring is unreachable or a store is failing.

      - alert: TaacoModelsRejected
        expr: >-
          sum by (instance) (rate(taaco_model_promotions_total{outcome="rejected"}[1h]))
          / sum by (instance) (rate(taaco_model_promotions_total[1h])) > 0.3
        for: 1h
        labels:
          severity: ticket
        annotations:
          summary: "More than 30 % of new models are not promoted on {{ $labels.instance }}"
          description: >-
            On the evaluation personas about 12 % of retrains fail the
            promotion check twice; far more means trainings are broken (a
            configuration change, bad concept scores) and people's feedback
            is not reaching their robots. GetModelInfo's latest_candidate
            says why for a user; the log event "model_not_promoted" names
            the reason without the user.

      - alert: TaacoPredictSlow
        expr: >-
          histogram_quantile(0.99,
            sum by (le, instance) (rate(taaco_predict_latency_seconds_bucket[5m])))
          > 0.05
        for: 10m
        labels:
          severity: ticket
        annotations:
          summary: "Predict p99 above 50 ms on {{ $labels.instance }}"
          description: >-
            Robots wait for their decisions. A warm Predict takes well under
            a millisecond; slow ones wait for concept scores (a slow LLM or
            concept-scoring) or for CPU. Check concept-scoring's latency and
            the replicas' CPU.

      - alert: TaacoLlmFailing
        expr: rate(taaco_llm_requests_total{outcome="failure"}[10m]) > 0
        for: 10m
        labels:
          severity: ticket
        annotations:
          summary: "The LLM fails to rate concept pairs"
          description: >-
            Pairs it could not rate are estimated meanwhile (answers are then
            discounted towards unsure). Check the endpoint, its key and its
            quota.

      - alert: TaacoLlmQuotaExhausted
        expr: >-
          sum(rate(taaco_rpc_requests_total{method="Score",code="RESOURCE_EXHAUSTED"}[10m])) > 0
        for: 10m
        labels:
          severity: ticket
        annotations:
          summary: "Callers exceed their quota of new pairs to rate"
          description: >-
            Concept-scoring refuses new pairs beyond
            --llm_new_pairs_per_minute per caller. A burst of new tasks
            explains it; a steady rate means the quota is too low for the
            deployment, or a caller misbehaves.

      - alert: TaacoDecisionsDropped
        expr: >-
          sum(rate(taaco_decisions_dropped_total[10m])) > 0
        for: 10m
        labels:
          severity: ticket
        annotations:
          summary: "Robots' decisions are not being recorded"
          description: >-
            Personalization answers Predicts but cannot journal them: its
            decision queue is full (the database is slow or stuck) or the
            engine refuses the writes. Those answers carry no decision_id,
            so caregivers cannot see or correct them. Check the storage
            alert and the database's latency; raise --decision_queue only
            for short bursts.

      - alert: TaacoAuditEventsLost
        expr: >-
          sum by (service) (rate(taaco_audit_events_total{result=~"dropped|failed"}[10m])) > 0
        for: 5m
        labels:
          severity: page
        annotations:
          summary: "{{ $labels.service }} is losing audit log entries"
          description: >-
            Calls that change people's data are served without an audit
            record (its queue is full, or the engine refuses the writes).
            Restore the storage; who did what meanwhile is only in the logs.

      - alert: TaacoConnectionsRefused
        expr: >-
          sum by (instance, service) (rate(taaco_connections_refused_total[5m])) > 0
        for: 5m
        labels:
          severity: ticket
        annotations:
          summary: "{{ $labels.service }} on {{ $labels.instance }} turns connections away"
          description: >-
            The service holds --max_connections connections and closes new
            ones on arrival; clients already connected are served, new ones
            (a robot that restarted) are not. Many idle connections from one
            place are a scan or a faulty client: block it. Otherwise add
            replicas or raise --max_connections with the descriptor limit.
