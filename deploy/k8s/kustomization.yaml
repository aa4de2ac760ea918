# SIAT landscapes on Kubernetes (README.md, "Kubernetes"): kubectl apply -k deploy/k8s
# Plain manifests, put together by Kustomize (built into kubectl): no template language to
# learn, every file valid as it stands (tests/ops/test_k8s.py validates each against the API
# schemas of current Kubernetes versions). Set your image with:
#   (cd deploy/k8s && kustomize edit set image siat-landscapes=registry.example.org/siat-landscapes:0.2.0)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: siat
resources:
  - namespace.yaml
  - config.yaml
  - api.yaml
  - hpa.yaml
  - pdb.yaml
  - redis.yaml
  - postgres.yaml
  - warm-job.yaml
images:
  - name: siat-landscapes
    newTag: latest
