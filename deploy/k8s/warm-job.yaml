# The warm-up: pre-renders the standard views (README.md, "Warm-up") into Redis, where every
# api pod finds them. Run it after each deploy (a Job runs once; replace it to run it again):
#   kubectl -n siat replace --force -f deploy/k8s/warm-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: siat-warm
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: warm
    app.kubernetes.io/part-of: siat-landscapes
spec:
  backoffLimit: 3
  activeDeadlineSeconds: 1800
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: siat-landscapes
        app.kubernetes.io/component: warm
    spec:
      restartPolicy: OnFailure
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      initContainers:
        # views warmed while Redis is not there would stay in this pod's disk, and go with it
        - name: wait-for-redis
          image: siat-landscapes
          imagePullPolicy: IfNotPresent
          command: ["python", "-c", "import socket, time\nwhile True:\n    try:\n        socket.create_connection(('siat-redis', 6379), 2).close(); break\n    except OSError:\n        time.sleep(2)"]
          resources:
            requests:
              cpu: 10m
              memory: 32Mi
            limits:
              cpu: 100m
              memory: 64Mi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
      containers:
        - name: warm
          image: siat-landscapes
          imagePullPolicy: IfNotPresent
          args: ["warm", "--processes", "2"]
          envFrom:
            - configMapRef:
                name: siat-config
          env:
            - name: LP_NUM_THREADS
              value: "1"  # two processes on two cores
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 3Gi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: cache
              mountPath: /var/cache/siat
      volumes:
        - name: cache
          emptyDir:
            sizeLimit: 1Gi
