# concept-scoring keeps its score and embedding cache in PostgreSQL, so it
# runs as any number of replicas: a pair is rated once and every replica
# serves the first rating stored. Only personalization calls it (mutual
# TLS), round robin over the headless Service.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: concept-scoring
spec:
  replicas: 2
  selector:
    matchLabels:
      app: concept-scoring
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels:
        app: concept-scoring
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
        prometheus.io/path: /metrics
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: concept-scoring
          image: taaco/concept-scoring:latest
          args:
            - --db=$(TAACO_DB_URL)
            - --metrics_listen=0.0.0.0:9464
            - --tls_cert=/etc/taaco/tls/server.pem
            - --tls_key=/etc/taaco/tls/server.key
            - --tls_client_ca=/etc/taaco/tls/ca.pem
            - --tls_client_auth=require
            - --auth_public_key=/etc/taaco/auth/public.pem
            - --log_pseudonym_key_file=/etc/taaco/auth/log-pseudonym.key
          env:
            # postgresql://USER@HOST:PORT/DATABASE, without the password.
            - name: TAACO_DB_URL
              valueFrom:
                secretKeyRef: {name: taaco-scoring-db, key: url}
            - name: PGPASSWORD
              valueFrom:
                secretKeyRef: {name: taaco-scoring-db, key: password}
            - name: OPENAI_API_KEY
              valueFrom:
                secretKeyRef:
                  name: taaco-llm
                  key: api-key
                  optional: true
          ports:
            - name: grpc
              containerPort: 50051
            - name: metrics
              containerPort: 9464
          # The gRPC health protocol over TLS with a client certificate, which
          # kubelet's own grpc probe cannot present.
          readinessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "--tls_client_cert=/etc/taaco/clients/concept-scoring.pem",
                        "--tls_client_key=/etc/taaco/clients/concept-scoring.key",
                        "127.0.0.1:50051", "taaco.v1.ConceptScoring"]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "--tls_client_cert=/etc/taaco/clients/concept-scoring.pem",
                        "--tls_client_key=/etc/taaco/clients/concept-scoring.key",
                        "127.0.0.1:50051"]
            initialDelaySeconds: 30
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests: {cpu: 250m, memory: 256Mi}
            limits: {cpu: "1", memory: 1Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
            - {name: tls, mountPath: /etc/taaco/tls, readOnly: true}
            - {name: clients, mountPath: /etc/taaco/clients, readOnly: true}
            - {name: auth, mountPath: /etc/taaco/auth, readOnly: true}
      volumes:
        - name: tmp
          emptyDir: {}
        - name: tls
          secret: {secretName: taaco-tls, defaultMode: 0440}
        - name: clients
          secret:
            secretName: taaco-client-certs
            defaultMode: 0440
            items:
              - {key: concept-scoring.pem, path: concept-scoring.pem}
              - {key: concept-scoring.key, path: concept-scoring.key}
        - name: auth
          secret: {secretName: taaco-auth, defaultMode: 0440}
---
apiVersion: v1
kind: Service
metadata:
  name: concept-scoring
spec:
  clusterIP: None
  selector:
    app: concept-scoring
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: concept-scoring
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app: concept-scoring
