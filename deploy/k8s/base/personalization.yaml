# personalization keeps model versions in PostgreSQL, so it runs as any
# number of replicas: any replica answers any user (loading a model it does
# not hold from the database), trains where a Train request lands (one
# replica per user at a time, by a lease in the database), and serves a
# version trained elsewhere within a second. Robots call it with a token;
# feedback-ingest with its certificate and token; both reach every replica
# through the headless Service, round robin.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: personalization
spec:
  replicas: 2
  selector:
    matchLabels:
      app: personalization
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels:
        app: personalization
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
        - name: personalization
          image: taaco/personalization:latest
          args:
            - --db=$(TAACO_DB_URL)
            # Headless: every replica, round robin.
            - --scoring_addr=dns:///concept-scoring:50051
            - --feedback_addr=dns:///feedback-ingest:50053
            - --metrics_listen=0.0.0.0:9464
            - --training_threads=2
            - --tls_cert=/etc/taaco/tls/server.pem
            - --tls_key=/etc/taaco/tls/server.key
            - --tls_client_ca=/etc/taaco/tls/ca.pem
            - --tls_client_auth=optional
            - --auth_public_key=/etc/taaco/auth/public.pem
            - --log_pseudonym_key_file=/etc/taaco/auth/log-pseudonym.key
            - --tls_ca=/etc/taaco/tls/ca.pem
            - --tls_client_cert=/etc/taaco/clients/personalization.pem
            - --tls_client_key=/etc/taaco/clients/personalization.key
            - --auth_token_file=/etc/taaco/tokens/personalization.token
          env:
            # postgresql://USER@HOST:PORT/DATABASE, without the password.
            - name: TAACO_DB_URL
              valueFrom:
                secretKeyRef: {name: taaco-personalization-db, key: url}
            - name: PGPASSWORD
              valueFrom:
                secretKeyRef: {name: taaco-personalization-db, key: password}
          ports:
            - name: grpc
              containerPort: 50052
            - name: metrics
              containerPort: 9464
          readinessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "127.0.0.1:50052", "taaco.v1.Personalization"]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "127.0.0.1:50052"]
            initialDelaySeconds: 30
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          # Two training threads of up to ~4 s each, and the resident models
          # (416 KB each, --max_resident_models 2000).
          resources:
            requests: {cpu: "1", memory: 1Gi}
            limits: {cpu: "2", memory: 3Gi}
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
            - {name: tokens, mountPath: /etc/taaco/tokens, readOnly: true}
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
              - {key: personalization.pem, path: personalization.pem}
              - {key: personalization.key, path: personalization.key}
        - name: auth
          secret: {secretName: taaco-auth, defaultMode: 0440}
        - name: tokens
          secret:
            secretName: taaco-service-tokens
            defaultMode: 0440
            items:
              - {key: personalization.token, path: personalization.token}
---
apiVersion: v1
kind: Service
metadata:
  name: personalization
spec:
  clusterIP: None
  selector:
    app: personalization
  ports:
    - {name: grpc, port: 50052, targetPort: grpc}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: personalization
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app: personalization
---
# Training is what saturates first (docs/scaling.md): scale on CPU.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: personalization
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: personalization
  minReplicas: 2
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
  behavior:
    # Trainings run for seconds: do not drop replicas on a short lull.
    scaleDown:
      stabilizationWindowSeconds: 300
