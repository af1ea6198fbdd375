# feedback-ingest keeps its state in PostgreSQL, so it runs as any number of
# replicas: the headless Service gives callers (personalization, caregiver
# apps' gateway) every replica's address for client-side round robin.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: feedback-ingest
spec:
  replicas: 2
  selector:
    matchLabels:
      app: feedback-ingest
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels:
        app: feedback-ingest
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
        - name: feedback-ingest
          image: taaco/feedback-ingest:latest
          args:
            - --db=$(TAACO_DB_URL)
            - --personalization_addr=dns:///personalization:50052
            - --data_dir=/etc/taaco/dataset
            - --metrics_listen=0.0.0.0:9464
            - --tls_cert=/etc/taaco/tls/server.pem
            - --tls_key=/etc/taaco/tls/server.key
            - --tls_client_ca=/etc/taaco/tls/ca.pem
            - --tls_client_auth=optional
            - --auth_public_key=/etc/taaco/auth/public.pem
            - --log_pseudonym_key_file=/etc/taaco/auth/log-pseudonym.key
            - --tls_ca=/etc/taaco/tls/ca.pem
            - --tls_client_cert=/etc/taaco/clients/feedback-ingest.pem
            - --tls_client_key=/etc/taaco/clients/feedback-ingest.key
            - --auth_token_file=/etc/taaco/tokens/feedback-ingest.token
          env:
            # postgresql://USER@HOST:PORT/DATABASE, without the password.
            - name: TAACO_DB_URL
              valueFrom:
                secretKeyRef: {name: taaco-feedback-db, key: url}
            # libpq reads it; never part of the URL or the command line.
            - name: PGPASSWORD
              valueFrom:
                secretKeyRef: {name: taaco-feedback-db, key: password}
          ports:
            - name: grpc
              containerPort: 50053
            - name: metrics
              containerPort: 9464
          readinessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "127.0.0.1:50053", "taaco.v1.FeedbackIngest"]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "127.0.0.1:50053"]
            initialDelaySeconds: 20
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests: {cpu: 250m, memory: 128Mi}
            limits: {cpu: "1", memory: 512Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
            - {name: dataset, mountPath: /etc/taaco/dataset, readOnly: true}
            - {name: tls, mountPath: /etc/taaco/tls, readOnly: true}
            - {name: clients, mountPath: /etc/taaco/clients, readOnly: true}
            - {name: auth, mountPath: /etc/taaco/auth, readOnly: true}
            - {name: tokens, mountPath: /etc/taaco/tokens, readOnly: true}
      volumes:
        - name: tmp
          emptyDir: {}
        # The factory vocabulary new users start from (concepts.json).
        - name: dataset
          configMap: {name: taaco-factory-vocabulary}
        - name: tls
          secret: {secretName: taaco-tls, defaultMode: 0440}
        - name: clients
          secret:
            secretName: taaco-client-certs
            defaultMode: 0440
            items:
              - {key: feedback-ingest.pem, path: feedback-ingest.pem}
              - {key: feedback-ingest.key, path: feedback-ingest.key}
        - name: auth
          secret: {secretName: taaco-auth, defaultMode: 0440}
        - name: tokens
          secret:
            secretName: taaco-service-tokens
            defaultMode: 0440
            items:
              - {key: feedback-ingest.token, path: feedback-ingest.token}
---
apiVersion: v1
kind: Service
metadata:
  name: feedback-ingest
spec:
  clusterIP: None
  selector:
    app: feedback-ingest
  ports:
    - {name: grpc, port: 50053, targetPort: grpc}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: feedback-ingest
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app: feedback-ingest
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: feedback-ingest
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: feedback-ingest
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
