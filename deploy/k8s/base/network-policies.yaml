# Only the calls the architecture makes: robots and apps reach
# personalization and feedback-ingest; the caregiver web app is reached on
# 8443 and reaches only those two; personalization reaches
# concept-scoring and feedback-ingest; feedback-ingest reaches
# personalization; each reaches PostgreSQL; concept-scoring reaches an LLM
# over HTTPS; Prometheus (namespace labelled taaco-monitoring=true) scrapes 9464.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: default-deny
spec:
  podSelector: {}
  policyTypes: ["Ingress", "Egress"]
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: concept-scoring
spec:
  podSelector:
    matchLabels: {app: concept-scoring}
  policyTypes: ["Ingress", "Egress"]
  ingress:
    - from:
        - podSelector:
            matchLabels: {app: personalization}
      ports:
        - {port: 50051, protocol: TCP}
    - from:
        - namespaceSelector:
            matchLabels: {taaco-monitoring: "true"}
      ports:
        - {port: 9464, protocol: TCP}
  egress:
    - ports:  # DNS
        - {port: 53, protocol: UDP}
        - {port: 53, protocol: TCP}
    - ports:  # an OpenAI-compatible LLM, if configured
        - {port: 443, protocol: TCP}
    - ports:  # PostgreSQL, outside the cluster or in it
        - {port: 5432, protocol: TCP}
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: personalization
spec:
  podSelector:
    matchLabels: {app: personalization}
  policyTypes: ["Ingress", "Egress"]
  ingress:
    - ports:  # robots (a token on every call) and feedback-ingest
        - {port: 50052, protocol: TCP}
    - from:
        - namespaceSelector:
            matchLabels: {taaco-monitoring: "true"}
      ports:
        - {port: 9464, protocol: TCP}
  egress:
    - ports:
        - {port: 53, protocol: UDP}
        - {port: 53, protocol: TCP}
    - to:
        - podSelector:
            matchLabels: {app: concept-scoring}
      ports:
        - {port: 50051, protocol: TCP}
    - to:
        - podSelector:
            matchLabels: {app: feedback-ingest}
      ports:
        - {port: 50053, protocol: TCP}
    - ports:  # PostgreSQL, outside the cluster or in it
        - {port: 5432, protocol: TCP}
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: feedback-ingest
spec:
  podSelector:
    matchLabels: {app: feedback-ingest}
  policyTypes: ["Ingress", "Egress"]
  ingress:
    - ports:  # caregiver apps (a token on every call) and personalization
        - {port: 50053, protocol: TCP}
    - from:
        - namespaceSelector:
            matchLabels: {taaco-monitoring: "true"}
      ports:
        - {port: 9464, protocol: TCP}
  egress:
    - ports:
        - {port: 53, protocol: UDP}
        - {port: 53, protocol: TCP}
    - to:
        - podSelector:
            matchLabels: {app: personalization}
      ports:
        - {port: 50052, protocol: TCP}
    - ports:  # PostgreSQL, outside the cluster or in it
        - {port: 5432, protocol: TCP}
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: caregiver-web
spec:
  podSelector:
    matchLabels: {app: caregiver-web}
  policyTypes: ["Ingress", "Egress"]
  ingress:
    - ports:  # caregivers' browsers, through the ingress or load balancer
        - {port: 8443, protocol: TCP}
  egress:
    - ports:
        - {port: 53, protocol: UDP}
        - {port: 53, protocol: TCP}
    - to:
        - podSelector:
            matchLabels: {app: personalization}
      ports:
        - {port: 50052, protocol: TCP}
    - to:
        - podSelector:
            matchLabels: {app: feedback-ingest}
      ports:
        - {port: 50053, protocol: TCP}
