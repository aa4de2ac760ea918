apiVersion: v1
kind: Namespace
metadata:
  name: siat
  labels:
    app.kubernetes.io/part-of: siat-landscapes
    # the pods run as non-root users without privileges: the "restricted" Pod Security Standard
    pod-security.kubernetes.io/enforce: restricted
