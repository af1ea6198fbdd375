# The three TAACo services, each a Deployment of stateless replicas on
# PostgreSQL, and the caregiver web app in front of two of them. Secrets and the factory vocabulary come from an overlay (see
# overlays/dev); PostgreSQL is an external dependency, one database per
# service, whose URL and password are the Secrets taaco-feedback-db,
# taaco-personalization-db and taaco-scoring-db.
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
  - caregiver-web.yaml
  - network-policies.yaml
