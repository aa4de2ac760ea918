# The service's settings (README.md, "Settings"), shared by the api pods and the warm-up Job.
apiVersion: v1
kind: ConfigMap
metadata:
  name: siat-config
  labels:
    app.kubernetes.io/name: siat-landscapes
    app.kubernetes.io/part-of: siat-landscapes
data:
  SIAT_REDIS_URL: redis://siat-redis:6379/0
  SIAT_CACHE_DIR: /var/cache/siat
  SIAT_CACHE_MEMORY_MB: "256"
  # the pod's own emptyDir (below its sizeLimit): Redis is the layer the pods share
  SIAT_CACHE_DISK_MB: "1024"
  SIAT_RENDER_TIMEOUT_S: "30"
  SIAT_MAX_N: "10"
  SIAT_MAX_SIZE: "4096"
  SIAT_LOG_JSON: "true"
  SIAT_LOG_LEVEL: info
  # the address SOAP clients find in the WSDL: set it to the URL users reach (the Ingress's)
  # SIAT_PUBLIC_URL: https://siat.example.org
