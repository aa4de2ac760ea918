"""Session-wide servers for the service tests."""
import httpx
import pytest
from servers import Server


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("srv")).start()
    yield s
    s.stop()


@pytest.fixture(scope="session")
def client(server):
    with httpx.Client(base_url=server.url, timeout=120) as c:
        yield c


@pytest.fixture(scope="session")
def small_server(tmp_path_factory):
    """Views limited to 256 px: for fuzzing, where renders must stay quick."""
    s = Server(tmp_path_factory.mktemp("fuzz"), max_size=256).start()
    yield s
    s.stop()


@pytest.fixture(scope="session")
def live_schema(small_server):
    import schemathesis
    return schemathesis.openapi.from_url(f"{small_server.url}/openapi.json")
