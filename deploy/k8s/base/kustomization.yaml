# The three TAACo services. Secrets and the factory vocabulary come from an
# overlay (see overlays/dev); PostgreSQL is an external dependency whose URL
# and password file are the taaco-feedback-db Secret.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: taaco
    includeSelectors: false
resources:
  - concept-scoring.yaml
  - personalization.yaml
  - feedback-ingest.yaml
  - network-policies.yaml
