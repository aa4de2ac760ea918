"""deploy/k8s: every manifest valid (kubernetes-validate, strict: no unknown field) against the
API schemas of the newest Kubernetes it knows and the two minors before it (the versions the
project supports), and wired together: selectors find their pods, probes hit the service's
health routes, the HPA and PDB name the api, settings are the service's own."""
import re

import kubernetes_validate
import pytest
import yaml
from kubernetes_validate.utils import all_versions, latest_version
from ops_testing import ROOT

from app.settings import Settings

K8S = ROOT / "deploy" / "k8s"
SETTINGS = {f"SIAT_{name.upper()}" for name in Settings.model_fields}
#: read by `siat serve` itself (its --workers)
CLI_ONLY = {"SIAT_WORKERS"}
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()


def minors() -> list[str]:
    """The newest Kubernetes minor kubernetes-validate has schemas for, and the two before it."""
    newest = tuple(int(x) for x in latest_version().split(".")[:2])
    assert newest >= (1, 33), f"kubernetes-validate knows only up to {latest_version()}: upgrade it"
    known = {tuple(int(x) for x in v.split(".")[:2]): v for v in all_versions()}
    return [known[(1, newest[1] - k)] for k in range(3) if (1, newest[1] - k) in known]


def documents() -> list[tuple[str, dict]]:
    kustomization = yaml.safe_load((K8S / "kustomization.yaml").read_text())
    out = []
    for name in kustomization["resources"]:
        out += [(name, d) for d in yaml.safe_load_all((K8S / name).read_text()) if d]
    return out


def find(kind: str, name: str | None = None) -> dict:
    found = [d for _, d in documents() if d["kind"] == kind and name in (None, d["metadata"]["name"])]
    assert len(found) == 1, f"{kind} {name}: {len(found)} found"
    return found[0]


def pods() -> list[tuple[str, dict]]:
    """(workload name, pod template) of every workload."""
    return [(d["metadata"]["name"], d["spec"]["template"]) for _, d in documents()
            if d["kind"] in ("Deployment", "StatefulSet", "Job")]


def test_kustomization_lists_every_manifest():
    kustomization = yaml.safe_load((K8S / "kustomization.yaml").read_text())
    files = {p.name for p in K8S.glob("*.yaml")} - {"kustomization.yaml"}
    assert set(kustomization["resources"]) == files
    assert kustomization["namespace"] == find("Namespace")["metadata"]["name"]
    assert [i["name"] for i in kustomization["images"]] == ["siat-landscapes"]


@pytest.mark.parametrize("version", minors())
def test_every_manifest_validates(version):
    docs = documents()
    assert len(docs) >= 10
    for name, doc in docs:
        try:
            kubernetes_validate.validate(doc, version, strict=True)
        except kubernetes_validate.ValidationError as e:
            pytest.fail(f"{name}: {doc['kind']} {doc['metadata']['name']}: {e.message} at "
                        f"{'.'.join(map(str, e.path))} (Kubernetes {version})")


def test_the_parts_the_issue_names():
    api = find("Deployment", "siat-api")
    for kind in ("HorizontalPodAutoscaler", "PodDisruptionBudget"):
        find(kind, "siat-api")
    find("Deployment", "siat-redis")
    assert find("StatefulSet", "siat-postgres")["spec"]["volumeClaimTemplates"]
    assert find("Job", "siat-warm")["spec"]["template"]["spec"]["containers"][0]["args"][0] == "warm"
    assert "replicas" not in api["spec"]  # the HPA owns the count


def matching(selector: dict) -> list[str]:
    """The workloads whose pods carry every label of `selector`."""
    return [name for name, t in pods() if selector.items() <= t["metadata"]["labels"].items()]


def test_every_selector_finds_its_pods():
    for _, d in documents():
        if d["kind"] in ("Deployment", "StatefulSet"):  # its own pods, and no other workload's
            assert matching(d["spec"]["selector"]["matchLabels"]) == [d["metadata"]["name"]]
        elif d["kind"] == "Service":
            assert matching(d["spec"]["selector"]) == [d["metadata"]["name"]]
    assert matching(find("PodDisruptionBudget")["spec"]["selector"]["matchLabels"]) == ["siat-api"]
    hpa = find("HorizontalPodAutoscaler")["spec"]
    assert hpa["scaleTargetRef"] == {"apiVersion": "apps/v1", "kind": "Deployment", "name": "siat-api"}
    assert 2 <= hpa["minReplicas"] < hpa["maxReplicas"]
    assert find("StatefulSet")["spec"]["serviceName"] == "siat-postgres"
    assert find("Service", "siat-postgres")["spec"]["clusterIP"] == "None"  # headless, for the StatefulSet


def test_api_probes_resources_and_shutdown():
    spec = find("Deployment", "siat-api")["spec"]["template"]["spec"]
    (c,) = spec["containers"]
    port = {p["name"]: p["containerPort"] for p in c["ports"]}
    assert port == {"http": int(re.search(r"SIAT_PORT=(\d+)", DOCKERFILE).group(1))}
    assert c["livenessProbe"]["httpGet"] == {"path": "/healthz", "port": "http"}
    assert c["readinessProbe"]["httpGet"] == {"path": "/readyz", "port": "http"}
    assert c["startupProbe"]["httpGet"]["path"] == "/healthz"
    graceful = int(re.search(r"timeout_graceful_shutdown=(\d+)", (ROOT / "app/cli.py").read_text()).group(1))
    pause = int(c["lifecycle"]["preStop"]["exec"]["command"][1])
    assert spec["terminationGracePeriodSeconds"] > graceful + pause  # SIGKILL never cuts a render short
    service = find("Service", "siat-api")["spec"]["ports"][0]
    assert service["targetPort"] == "http"


@pytest.mark.parametrize("workload, template", pods())
def test_every_container_has_requests_limits_and_no_privileges(workload, template):
    spec = template["spec"]
    assert spec["securityContext"]["runAsNonRoot"] is True
    assert spec["securityContext"]["seccompProfile"]["type"] == "RuntimeDefault"
    assert spec["automountServiceAccountToken"] is False
    for c in spec.get("initContainers", []) + spec["containers"]:
        for kind in ("requests", "limits"):
            assert {"cpu", "memory"} <= set(c["resources"][kind]), (workload, c["name"], kind)
        assert c["securityContext"]["allowPrivilegeEscalation"] is False
        assert c["securityContext"]["capabilities"]["drop"] == ["ALL"]
        if c["image"] == "siat-landscapes":  # the image's own non-root user
            assert f"{spec['securityContext']['runAsUser']}:{spec['securityContext']['runAsGroup']}" == \
                re.search(r"^USER (\S+)", DOCKERFILE, re.M).group(1)


def test_settings_are_the_services_and_point_at_the_services():
    config = find("ConfigMap", "siat-config")["data"]
    env = dict(config)
    for _, template in pods():
        for c in template["spec"]["containers"]:
            env |= {e["name"]: e.get("value", "") for e in c.get("env", [])}
            assert all(r["configMapRef"]["name"] == "siat-config" for r in c.get("envFrom", []))
    named = {k for k in env if k.startswith("SIAT_")}
    assert named - CLI_ONLY <= SETTINGS, named - CLI_ONLY - SETTINGS
    s = Settings(**{k.removeprefix("SIAT_").lower(): v for k, v in config.items()})  # every value valid
    services = {d["metadata"]["name"]: d["spec"]["ports"][0]["port"] for _, d in documents()
                if d["kind"] == "Service"}
    assert re.fullmatch(rf"redis://siat-redis:{services['siat-redis']}/\d+", s.redis_url)
    pg_port = services["siat-postgres"]
    assert re.fullmatch(rf"postgresql://siat:\$\(POSTGRES_PASSWORD\)@siat-postgres:{pg_port}/siat",
                        env["SIAT_SPEC_DB_URL"])
    mounts = {m["mountPath"] for c in find("Deployment", "siat-api")["spec"]["template"]["spec"]["containers"]
              for m in c["volumeMounts"]}
    assert s.cache_dir in mounts
    # the same Secret gives PostgreSQL its password and the api its URL
    pg = find("StatefulSet")["spec"]["template"]["spec"]["containers"][0]["env"]
    refs = [e["valueFrom"]["secretKeyRef"] for _, t in pods() for c in t["spec"]["containers"]
            for e in c.get("env", []) if e["name"] == "POSTGRES_PASSWORD"]
    assert len(refs) == 2 and refs[0] == refs[1] and any(e["name"] == "POSTGRES_PASSWORD" for e in pg)
