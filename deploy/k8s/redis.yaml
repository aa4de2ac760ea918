# Redis, the render cache the api pods share: a cache, not a database (no persistence, least
# recently used out at maxmemory), so one replica and no volume; if it restarts the pods go on
# from their own layers and pick it up again by themselves. Specs are not kept here but in
# PostgreSQL (postgres.yaml).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: siat-redis
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: redis
    app.kubernetes.io/part-of: siat-landscapes
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: siat-landscapes
      app.kubernetes.io/component: redis
  template:
    metadata:
      labels:
        app.kubernetes.io/name: siat-landscapes
        app.kubernetes.io/component: redis
        app.kubernetes.io/part-of: siat-landscapes
    spec:
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 999  # the image's redis user
        runAsGroup: 999
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: redis
          image: redis:7-alpine
          args: ["redis-server", "--save", "", "--appendonly", "no",
                 "--maxmemory", "1gb", "--maxmemory-policy", "allkeys-lru"]
          ports:
            - name: redis
              containerPort: 6379
          resources:
            requests:
              cpu: 100m
              memory: 1280Mi
            limits:
              cpu: "1"
              memory: 1536Mi  # maxmemory (1gb) and Redis's own overhead
          livenessProbe:
            tcpSocket:
              port: redis
            periodSeconds: 15
          readinessProbe:
            exec:
              command: ["redis-cli", "ping"]
            periodSeconds: 5
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          emptyDir:
            sizeLimit: 64Mi
---
apiVersion: v1
kind: Service
metadata:
  name: siat-redis
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: redis
    app.kubernetes.io/part-of: siat-landscapes
spec:
  selector:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: redis
  ports:
    - name: redis
      port: 6379
      targetPort: redis
