# PostgreSQL, the durable store of the landscapes users POST (engine/specstore.py): every id
# handed out resolves for good, whatever happens to the api pods and the caches. One replica on
# a PersistentVolume. Its password is a Secret you create first (README.md, "Kubernetes"):
#   kubectl -n siat create secret generic siat-postgres --from-literal=password="$(openssl rand -hex 24)"
# A managed PostgreSQL instead: leave this file out of kustomization.yaml and point
# SIAT_SPEC_DB_URL (api.yaml) at it.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: siat-postgres
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: postgres
    app.kubernetes.io/part-of: siat-landscapes
spec:
  serviceName: siat-postgres
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: siat-landscapes
      app.kubernetes.io/component: postgres
  template:
    metadata:
      labels:
        app.kubernetes.io/name: siat-landscapes
        app.kubernetes.io/component: postgres
        app.kubernetes.io/part-of: siat-landscapes
    spec:
      terminationGracePeriodSeconds: 60  # a clean shutdown writes its checkpoint
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 70  # the image's postgres user (alpine)
        runAsGroup: 70
        fsGroup: 70
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: postgres
          image: postgres:16-alpine
          ports:
            - name: postgres
              containerPort: 5432
          env:
            - name: POSTGRES_USER
              value: siat
            - name: POSTGRES_DB
              value: siat
            - name: POSTGRES_PASSWORD
              valueFrom:
                secretKeyRef:
                  name: siat-postgres
                  key: password
            - name: PGDATA  # below the volume's root, which may hold lost+found
              value: /var/lib/postgresql/data/pgdata
          resources:
            requests:
              cpu: 100m
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 512Mi
          livenessProbe:
            exec:
              command: ["pg_isready", "-U", "siat", "-d", "siat"]
            periodSeconds: 15
            failureThreshold: 4
          readinessProbe:
            exec:
              command: ["pg_isready", "-U", "siat", "-d", "siat"]
            periodSeconds: 5
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/postgresql/data
            - name: run
              mountPath: /var/run/postgresql
      volumes:
        - name: run
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 5Gi  # a spec is ~1 KB: millions of landscapes
---
apiVersion: v1
kind: Service
metadata:
  name: siat-postgres
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: postgres
    app.kubernetes.io/part-of: siat-landscapes
spec:
  clusterIP: None  # the StatefulSet's own (headless) Service: siat-postgres resolves to its pod
  selector:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: postgres
  ports:
    - name: postgres
      port: 5432
      targetPort: postgres
