# The base with PostgreSQL run in the cluster by CloudNativePG instead of
# an external server: every service's --db points at the Cluster's primary
# (taaco-db-rw), with the password from the operator's Secret and the
# server's certificate verified against the operator's CA. The other
# Secrets and the ConfigMap come from secrets/ as in overlays/dev (which
# shows the commands); no database credentials are needed there.
#   kubectl apply -k deploy/k8s/overlays/cloudnative-pg
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: taaco
resources:
  - namespace.yaml
  - ../../base
  - database.yaml
patches:
  - path: database-connection.yaml  # the services (the app has no database)
    target:
      kind: Deployment
      name: concept-scoring|personalization|feedback-ingest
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
configMapGenerator:
  - name: taaco-factory-vocabulary
    files:
      - secrets/concepts.json
