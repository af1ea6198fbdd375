# A development namespace with the credentials scripts/dev-certs and
# taaco-admin make, and the dataset's factory vocabulary:
#   bash scripts/dev-certs deploy/k8s/overlays/dev/secrets
#   for s in personalization feedback-ingest; do
#     build/bin/taaco-admin token --key=deploy/k8s/overlays/dev/secrets/auth/private.pem \
#       --role=service --sub=$s --ttl=720h > deploy/k8s/overlays/dev/secrets/$s.token
#   done
#   cp ../shared/taaco-data/concepts.json deploy/k8s/overlays/dev/secrets/
#   for db in feedback personalization scoring; do
#     printf 'postgresql://taaco_%s@postgres:5432/taaco_%s' $db $db \
#       > deploy/k8s/overlays/dev/secrets/$db-db-url
#     printf '%s' "$PASSWORD_OF_THAT_ROLE" > deploy/k8s/overlays/dev/secrets/$db-db-password
#   done
#   kubectl apply -k deploy/k8s/overlays/dev
# (secrets/ is ignored by git.) The signing key stays out of the cluster.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: taaco-dev
resources:
  - namespace.yaml
  - ../../base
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
