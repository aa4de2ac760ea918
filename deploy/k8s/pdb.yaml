# A node drain or cluster upgrade takes at most one api pod at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: siat-api
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/component: api
    app.kubernetes.io/part-of: siat-landscapes
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: siat-landscapes
      app.kubernetes.io/component: api
