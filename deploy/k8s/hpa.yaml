# More api pods when their CPU (renders) is busy, fewer when idle. A render takes one pod's
# cores for a fraction of a second; hits from Redis cost next to nothing.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: siat-api
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: api
    app.kubernetes.io/part-of: siat-landscapes
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: siat-api
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300  # a burst of renders is not a reason to drop pods at once
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
