"""The README's Operations section tells the truth: its settings table is made from
app/settings.py, and every SIAT_* name it mentions is a setting or a compose variable."""
import re

from ops_testing import ROOT, settings_table

from app.settings import Settings

README = (ROOT / "README.md").read_text()
OPS = README[README.index("\n## Operations\n"):]


def test_operations_is_the_last_section():
    assert not re.search(r"^## ", OPS[len("\n## Operations\n"):], re.M)


def test_settings_table_is_the_settings():
    assert settings_table() in OPS, "regenerate it: python tests/ops/ops_testing.py"
    for name in Settings.model_fields:
        assert f"`SIAT_{name.upper()}`" in OPS


def test_every_variable_named_exists():
    compose = "".join((ROOT / "docker" / f).read_text() for f in ("compose.yaml", "compose.gpu.yaml"))
    known = ({f"SIAT_{n.upper()}" for n in Settings.model_fields}
             | set(re.findall(r"\$\{(SIAT_[A-Z_]+)", compose)))
    named = set(re.findall(r"\bSIAT_[A-Z_]+[A-Z]\b", OPS))
    assert named - known - {"SIAT_WORKERS"} == set()  # SIAT_WORKERS: siat serve's own
    for path in re.findall(r"`((?:docker|deploy)/[\w./-]+)`", OPS):
        assert (ROOT / path).exists(), path
    # the Kubernetes table says what each manifest is
    described = set(re.findall(r"^\| `([\w-]+\.yaml)` \|", OPS[OPS.index("### Kubernetes"):], re.M))
    manifests = {p.name for p in (ROOT / "deploy/k8s").glob("*.yaml")} - {"kustomization.yaml",
                                                                           "namespace.yaml"}
    assert described == manifests
