# Production: pinned images, more replicas, and the same
# Secrets and ConfigMap as overlays/dev, made from the operator's own CA,
# keys, tokens and database credentials in secrets/ (ignored by git).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: taaco
resources:
  - namespace.yaml
  - ../../base
images:
  - {name: taaco/concept-scoring, newName: registry.example.org/taaco/concept-scoring, newTag: "1.0.0"}
  - {name: taaco/personalization, newName: registry.example.org/taaco/personalization, newTag: "1.0.0"}
  - {name: taaco/feedback-ingest, newName: registry.example.org/taaco/feedback-ingest, newTag: "1.0.0"}
patches:
  - target: {kind: HorizontalPodAutoscaler, name: feedback-ingest}
    patch: |-
      - op: replace
        path: /spec/minReplicas
        value: 3
  - target: {kind: Deployment, name: feedback-ingest}
    patch: |-
      - op: replace
        path: /spec/replicas
        value: 3
  - target: {kind: HorizontalPodAutoscaler, name: personalization}
    patch: |-
      - op: replace
        path: /spec/minReplicas
        value: 3
      - op: replace
        path: /spec/maxReplicas
        value: 40
  - target: {kind: Deployment, name: personalization}
    patch: |-
      - op: replace
        path: /spec/replicas
        value: 3
secretGenerator:
  - name: taaco-tls
    files:
      - secrets/ca.pem
      - secrets/server.pem
      - secrets/server.key
  - name: taaco-client-certs
    files:
      - secrets/concept-scoring.pem
      - secrets/concept-scoring.key
      - secrets/personalization.pem
      - secrets/personalization.key
      - secrets/feedback-ingest.pem
      - secrets/feedback-ingest.key
  - name: taaco-auth
    files:
      - public.pem=secrets/auth/public.pem
      - log-pseudonym.key=secrets/auth/log-pseudonym.key
  - name: taaco-service-tokens
    files:
      - secrets/personalization.token
      - secrets/feedback-ingest.token
  - name: taaco-feedback-db
    files:
      - url=secrets/feedback-db-url
      - password=secrets/feedback-db-password
  - name: taaco-personalization-db
    files:
      - url=secrets/personalization-db-url
      - password=secrets/personalization-db-password
  - name: taaco-scoring-db
    files:
      - url=secrets/scoring-db-url
      - password=secrets/scoring-db-password
configMapGenerator:
  - name: taaco-factory-vocabulary
    files:
      - secrets/concepts.json
