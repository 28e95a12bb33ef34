# N nbflipd replicas on one PostgreSQL store and one ReadWriteMany volume. Each pod is a node
# named after itself; a pod that dies loses its running job to another replica within about
# 11 s (the lease), which resumes it from its checkpoint (docs/ARCHITECTURE.md section 10).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: nbflip
  labels: {app.kubernetes.io/name: nbflip}
spec:
  replicas: 3
  selector:
    matchLabels: {app.kubernetes.io/name: nbflip}
  template:
    metadata:
      labels: {app.kubernetes.io/name: nbflip}
    spec:
      # SIGTERM: running jobs checkpoint and go back to the front of the queue.
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: nbflipd
          image: localhost/nbflip:latest  # the image the repository's Dockerfile builds
          args: ["--node-name", "$(POD_NAME)", "--workers", "1"]
          env:
            - name: POD_NAME
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            - name: NBFLIP_STORE
              valueFrom: {secretKeyRef: {name: nbflip, key: store-url}}
            - name: NBFLIP_TOKEN
              valueFrom: {secretKeyRef: {name: nbflip, key: token}}
          ports:
            - {name: http, containerPort: 8080}
          # /healthz answers 503 while the database is unreachable: take the pod out of the
          # Service then, but do not restart it (liveness only checks that it listens).
          readinessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: http}
            periodSeconds: 10
            failureThreshold: 6
          volumeMounts:
            - {name: data, mountPath: /data}
          resources:
            requests: {cpu: "2", memory: 2Gi}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: nbflip-data}
