# The caregiver web app: stateless replicas serving the app over HTTPS on
# 8443 and forwarding each call, with the signed-in caregiver's own token,
# to personalization and feedback-ingest. It holds no identity of its own:
# it mounts only the CA and its server certificate (no client certificate,
# no token). Publish it through the cluster's ingress or load balancer with
# TLS passed through (the app sends HSTS; its certificate must name the
# address caregivers open).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: caregiver-web
spec:
  replicas: 2
  selector:
    matchLabels:
      app: caregiver-web
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels:
        app: caregiver-web
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: caregiver-web
          image: taaco/caregiver-web:latest
          args:
            - --personalization_addr=dns:///personalization:50052
            - --feedback_addr=dns:///feedback-ingest:50053
            - --tls_cert=/etc/taaco/tls/server.pem
            - --tls_key=/etc/taaco/tls/server.key
            - --tls_ca=/etc/taaco/tls/ca.pem
          ports:
            - name: https
              containerPort: 8443
          readinessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "https://127.0.0.1:8443/healthz"]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: ["taaco-health-probe", "--tls_ca=/etc/taaco/tls/ca.pem",
                        "https://127.0.0.1:8443/healthz"]
            initialDelaySeconds: 10
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 6
          resources:
            requests: {cpu: 50m, memory: 32Mi}
            limits: {cpu: 500m, memory: 128Mi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
            - {name: tls, mountPath: /etc/taaco/tls, readOnly: true}
      volumes:
        - name: tmp
          emptyDir: {}
        - name: tls
          secret: {secretName: taaco-tls, defaultMode: 0440}
---
apiVersion: v1
kind: Service
metadata:
  name: caregiver-web
spec:
  selector:
    app: caregiver-web
  ports:
    - {name: https, port: 443, targetPort: https}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: caregiver-web
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app: caregiver-web
