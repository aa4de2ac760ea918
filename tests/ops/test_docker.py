"""docker/ without a Docker engine: hadolint and shellcheck (from PyPI), the compose files parsed
and checked against the service's real settings, nginx.conf against compose."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ops_testing import ROOT

from app.settings import Settings

DOCKER = ROOT / "docker"
BIN = Path(sys.executable).parent
#: SIAT_* variables that are not Settings fields: `siat serve --workers` reads SIAT_WORKERS.
CLI_ONLY = {"SIAT_WORKERS"}
SETTINGS = {f"SIAT_{name.upper()}" for name in Settings.model_fields}


def tool(name: str) -> str:
    path = shutil.which(name, path=str(BIN)) or shutil.which(name)
    assert path, f"{name} not found: pip install -e '.[test]' installs it"
    return path


def compose(name="compose.yaml") -> dict:
    return yaml.safe_load((DOCKER / name).read_text())


def resolved(value) -> str:
    """A compose value with ${NAME:-default} taken at its default, as with an empty .env."""
    return re.sub(r"\$\{[A-Z0-9_]+:-([^}]*)\}", r"\1", str(value))


def siat_env(service: dict) -> dict[str, str]:
    return {k: resolved(v) for k, v in service.get("environment", {}).items() if k.startswith("SIAT_")}


def test_dockerfile_passes_hadolint():
    r = subprocess.run([tool("hadolint"), "--no-color", str(DOCKER / "Dockerfile")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_entrypoint_passes_shellcheck():
    r = subprocess.run([tool("shellcheck"), str(DOCKER / "entrypoint.sh")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_dockerfile_runtime():
    text = (DOCKER / "Dockerfile").read_text()
    # multi-stage, both on BASE, which is what users pull unless told otherwise
    assert re.search(r"^ARG BASE=python:3\.11-slim$", text, re.M)
    stages = re.findall(r"^FROM (\S+)", text, re.M)
    assert stages == ["${BASE}", "${BASE}"]
    # the two bases keep Python in different places: the Dockerfile names neither
    assert "/usr/local/bin/python" not in text and "/usr/bin/python" not in text
    # the same system packages as scripts/bootstrap.sh (EGL, Mesa's llvmpipe, numba's libgomp)
    boot = re.search(r"^pkgs=\(([^)]+)\)", (ROOT / "scripts/bootstrap.sh").read_text(), re.M).group(1).split()
    installed = re.search(r"apt-get install -y --no-install-recommends ([^\\\n]+)", text).group(1).split()
    assert set(installed) == set(boot) - {"ca-certificates"}
    user = re.findall(r"^USER (\S+)", text, re.M)
    assert user and all(u.split(":")[0] not in ("0", "root") for u in user)
    env = dict(re.findall(r"\b([A-Z][A-Z0-9_]+)=(\S+)", " ".join(re.findall(r"^ENV (.+?)(?<!\\)$", text,
                                                                           re.M | re.S))))
    assert {k for k in env if k.startswith("SIAT_")} <= SETTINGS | CLI_ONLY
    assert env["NUMBA_CACHE_DIR"] in re.search(r"install -d -o siat -g siat ([^\n]+)", text).group(1)
    assert re.search(r"^RUN .*siat warm ", text, re.M)  # kernels compiled at build time
    assert re.search(r'^HEALTHCHECK .*CMD \["siat-entrypoint", "healthcheck"\]', text, re.M)
    assert 'ENTRYPOINT ["siat-entrypoint"]' in text
    ignore = (DOCKER / "Dockerfile.dockerignore").read_text().split()
    for src in re.findall(r"^COPY (?!--from)(.+) \S+$", text, re.M):
        for path in src.split():
            assert f"!{path.rstrip('/')}" in ignore, f"{path} is COPYed but not in the build context"


def test_compose_services_healthchecks_and_order():
    c = compose()
    services = c["services"]
    assert set(services) == {"api", "redis", "postgres", "nginx", "warm"}
    for name in ("api", "redis", "postgres", "nginx"):
        assert services[name]["healthcheck"]["test"], name
    api, nginx, warm = services["api"], services["nginx"], services["warm"]
    assert int(resolved(api["deploy"]["replicas"])) >= 2
    assert "ports" not in api and "ports" not in services["postgres"]  # reached through nginx only
    assert api["depends_on"]["redis"]["condition"] == "service_healthy"
    assert api["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert nginx["depends_on"]["api"]["condition"] == "service_healthy"
    assert warm["profiles"] == ["warm"] and warm["command"][0] == "warm" and warm["restart"] == "no"
    assert warm["depends_on"]["redis"]["condition"] == "service_healthy"
    assert api["healthcheck"]["test"] == ["CMD", "siat-entrypoint", "healthcheck"]
    graceful = int(re.search(r"timeout_graceful_shutdown=(\d+)", (ROOT / "app/cli.py").read_text()).group(1))
    assert float(api["stop_grace_period"].rstrip("s")) > graceful  # docker stop must not cut renders short


@pytest.mark.parametrize("service", ["api", "warm"])
def test_compose_env_is_real_settings(service, monkeypatch):
    env = siat_env(compose()["services"][service])
    assert set(env) - CLI_ONLY <= SETTINGS, f"not settings: {set(env) - CLI_ONLY - SETTINGS}"
    for name in [k for k in os.environ if k.startswith("SIAT_")]:
        monkeypatch.delenv(name)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    settings = Settings()  # read as the container reads them: each default is valid for its field
    assert settings.redis_url == "redis://redis:6379/0" and "redis" in compose()["services"]
    mounts = {m.split(":")[1] for m in compose()["services"][service]["volumes"]}
    assert settings.cache_dir in mounts  # the caches live on the volume
    assert env.get("SIAT_LOG_JSON") == "true"
    if service == "api":  # the spec store is the compose PostgreSQL, with the password it was given
        pg = compose()["services"]["postgres"]["environment"]
        assert env["SIAT_SPEC_DB_URL"] == (f"postgresql://{pg['POSTGRES_USER']}:{resolved(pg['POSTGRES_PASSWORD'])}"
                                           f"@postgres:5432/{pg['POSTGRES_DB']}")
        assert settings.spec_db_url == env["SIAT_SPEC_DB_URL"]  # read by the service as its setting
        assert "siat-specs:/var/lib/postgresql/data" in compose()["services"]["postgres"]["volumes"]


def test_nginx_proxies_to_the_api_replicas():
    c = compose()
    api_port = resolved(c["services"]["api"]["environment"]["SIAT_PORT"])
    conf = (DOCKER / "nginx.conf").read_text()
    assert conf.count("{") == conf.count("}")
    assert re.search(rf"server api:{api_port} resolve;", conf)
    assert "proxy_pass http://siat_api;" in conf
    for header in ("X-Forwarded-Proto", "X-Forwarded-Host", "X-Request-ID"):
        assert f"proxy_set_header {header} " in conf  # the WSDL address, one request id
    read_timeout = int(re.search(r"proxy_read_timeout (\d+)s;", conf).group(1))
    assert read_timeout > Settings().render_timeout_s  # the service answers 503 first
    nginx = c["services"]["nginx"]
    assert any(v.endswith(":/etc/nginx/nginx.conf:ro") and v.startswith("./nginx.conf")
               for v in nginx["volumes"])
    assert nginx["ports"] and nginx["ports"][0].endswith(":80") and "listen 80;" in conf
    assert "/nginx-health" in " ".join(nginx["healthcheck"]["test"]) and "location = /nginx-health" in conf


def test_gpu_override():
    gpu = compose("compose.gpu.yaml")["services"]
    assert set(gpu) == {"api"}
    env = gpu["api"]["environment"]
    assert "graphics" in env["NVIDIA_DRIVER_CAPABILITIES"].split(",")  # EGL from the NVIDIA driver
    device = gpu["api"]["deploy"]["resources"]["reservations"]["devices"][0]
    assert device["driver"] == "nvidia" and {"gpu", "graphics"} <= set(device["capabilities"])
    assert set(siat_env(gpu["api"])) - CLI_ONLY <= SETTINGS
