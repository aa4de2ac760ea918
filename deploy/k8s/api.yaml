# The API: stateless replicas (the HorizontalPodAutoscaler in hpa.yaml sets how many), one
# uvicorn worker each (Prometheus metrics are per worker: one per pod keeps a scrape whole;
# scale with pods, not workers), sharing Redis; landscapes POSTed go to PostgreSQL (postgres.yaml).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: siat-api
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: api
    app.kubernetes.io/part-of: siat-landscapes
spec:
  # no replicas: the HPA owns the count (a fixed one here would reset it at every apply)
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: siat-landscapes
      app.kubernetes.io/component: api
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0  # a new pod is ready (EGL up, cache answering) before an old one goes
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: siat-landscapes
        app.kubernetes.io/component: api
        app.kubernetes.io/part-of: siat-landscapes
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8000"
        prometheus.io/path: /metrics
    spec:
      # siat serve lets in-flight requests (renders included) finish for up to 30 s on SIGTERM;
      # the preStop pause first lets the Service stop sending new ones
      terminationGracePeriodSeconds: 45
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001  # the image's user (docker/Dockerfile)
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: siat-landscapes
              app.kubernetes.io/component: api
      containers:
        - name: api
          image: siat-landscapes
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8000
          envFrom:
            - configMapRef:
                name: siat-config
          env:
            - name: SIAT_WORKERS
              value: "1"
            # Mesa's llvmpipe renders with as many threads as the node has cores: as many as
            # the CPU limit instead
            - name: LP_NUM_THREADS
              value: "2"
            - name: POSTGRES_PASSWORD
              valueFrom:
                secretKeyRef:
                  name: siat-postgres
                  key: password
            # the durable spec store (engine/specstore.py); the password must be URL-safe
            - name: SIAT_SPEC_DB_URL
              value: postgresql://siat:$(POSTGRES_PASSWORD)@siat-postgres:5432/siat
          resources:
            # a worker needs ~0.6 GB besides its memory cache (SIAT_CACHE_MEMORY_MB, 256)
            requests:
              cpu: "1"
              memory: 1Gi
              ephemeral-storage: 1Gi
            limits:
              cpu: "2"
              memory: 2Gi
              ephemeral-storage: 3Gi
          # no traffic before the first start is done (kernels loaded, EGL up)
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 60
          # restarted when it stops answering (it answers while renders run)
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 15
            timeoutSeconds: 5
            failureThreshold: 3
          # out of the Service while EGL or the cache is not usable
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          lifecycle:
            preStop:
              exec:
                command: ["sleep", "5"]
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
            # not read-only: numba's kernel cache (NUMBA_CACHE_DIR, compiled into the image) must
            # be writable where it lies, and an emptyDir there would hide the compiled kernels
            readOnlyRootFilesystem: false
          volumeMounts:
            - name: cache
              mountPath: /var/cache/siat
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: cache
          emptyDir:
            sizeLimit: 2Gi
        - name: tmp
          emptyDir:
            sizeLimit: 256Mi
---
apiVersion: v1
kind: Service
metadata:
  name: siat-api
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: api
    app.kubernetes.io/part-of: siat-landscapes
spec:
  selector:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: api
  ports:
    - name: http
      port: 80
      targetPort: http
