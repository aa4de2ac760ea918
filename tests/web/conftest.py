"""A real server and one real Chromium for the browser tests (and the viewer API's tests)."""

import httpx
import pytest
from web_testing import Browser, chromium_available, load_server_class


@pytest.fixture(scope="session")
def web_server(tmp_path_factory):
    s = load_server_class()(tmp_path_factory.mktemp("web")).start()
    yield s
    s.stop()


@pytest.fixture(scope="session")
def api(web_server):
    with httpx.Client(base_url=web_server.url, timeout=120) as c:
        yield c


@pytest.fixture(scope="session")
def browser():
    if not chromium_available():
        pytest.fail("Chromium is not installed: run .ci/run or apt-get install chromium")
    b = Browser()
    yield b
    b.close()
