"""SOAP as the SIAT Flex client meets it: zeep from the live WSDL, a raw Flex envelope, the guard."""
import io

import httpx
import pytest
import zeep
from landscapes import preset_landscape
from PIL import Image
from zeep.exceptions import Fault

from engine.render import ViewParams, render_view

SOAP_ENV = "http://schemas.xmlsoap.org/soap/envelope/"


@pytest.fixture(scope="module")
def soap(server):
    return zeep.Client(f"{server.url}/soap?wsdl")


def test_wsdl_address_is_the_server(soap, server):
    service = soap.wsdl.services["SiatLandscapes"]
    assert service.ports["SiatLandscapes"].binding_options["address"] == f"{server.url}/soap"


def test_wsdl_address_behind_a_proxy(server):
    wsdl = httpx.get(f"{server.url}/soap?wsdl", headers={"X-Forwarded-Proto": "https",
                                                          "X-Forwarded-Host": "siat.example.org"}).text
    assert 'location="https://siat.example.org/soap"' in wsdl


def test_list_regions(soap):
    regions = soap.service.ListRegions()
    assert {r.id for r in regions} == {"RO024", "MT00", "DE14", "SE061"}
    assert list(regions[0].scenarios.string) == ["baseline", "CAP209", "CAP219"]


def test_get_view_returns_jpeg(soap):
    data = soap.service.GetView(landscape="DE14", scenario="CAP209", style="realistic", yaw=200.0, pitch=25.0,
                                width=400, height=300, quality=85, highlight=True)
    img = Image.open(io.BytesIO(data))
    assert img.format == "JPEG" and img.size == (400, 300)


def test_get_view_is_the_view_rest_and_the_renderer_give(soap, client):
    """GetView's elements map onto the view REST's query names: asked first (rendered for it),
    the view is then a hit for REST under the same ETag, and a render of the same view in this
    process gives the same bytes."""
    fields = dict(style="schematic", yaw=123.0, pitch=33.0, distance=2500.0, aov=50.0, roll=4.0, width=300,
                  height=200, quality=77, highlight=True, legend=True, datetime="2025-04-02T10:30:00",
                  antialias=False)
    data = soap.service.GetView(landscape="DE14", scenario="CAP209", **fields)
    query = {k: str(v).lower() if isinstance(v, bool) else str(v) for k, v in fields.items()}
    rest = client.get("/api/v1/landscapes/DE14/views/CAP209.jpg", params=query)
    assert rest.status_code == 200 and rest.headers["x-cache"] == "HIT"
    assert rest.content == data
    assert render_view(preset_landscape("DE14"), "CAP209", ViewParams(**fields)) == data


def test_get_grid_and_create(soap, client):
    text = soap.service.GetGrid(landscape="MT00", layer="baseline")
    assert text.startswith("ncols 257\nnrows 257\n")
    assert text == client.get("/api/v1/landscapes/MT00/grids/baseline.asc").text
    spec = ('{"region": "S1", "n": 5, "elevation": {"hills": 1}, "scenarios": {"baseline": '
            '{"arable_land": 60, "forest": 40, "pastures": 0, "artificial_surfaces": 0, '
            '"permanent_crops": 0, "open_spaces": 0, "water_bodies": 0, "semi_natural_vegetation": 0, '
            '"shrubs_herbaceous": 0}}}')
    ident = soap.service.CreateLandscape(spec=spec)
    assert client.get(f"/api/v1/landscapes/{ident}").json()["shape"] == [33, 33]


@pytest.mark.parametrize("call, words", [
    (lambda s: s.service.GetView(landscape="NOPE"), "no such landscape"),
    (lambda s: s.service.GetView(landscape="DE14", pitch=100.0), "pitch"),
    (lambda s: s.service.GetView(landscape="DE14", width=9000),
     "width: Input should be less than or equal to 4096"),
    (lambda s: s.service.GetGrid(landscape="DE14", layer="nope"), "no such layer"),
    (lambda s: s.service.CreateLandscape(spec="{not json"), "spec: not valid JSON"),
    (lambda s: s.service.CreateLandscape(spec='{"region": "X"}'), "scenarios"),
])
def test_bad_input_is_a_client_fault_with_the_rest_message(soap, call, words):
    with pytest.raises(Fault) as e:
        call(soap)
    assert e.value.code.endswith("Client") and words in e.value.message


FLEX_GETVIEW = """<?xml version="1.0" encoding="utf-8"?>
<SOAP-ENV:Envelope xmlns:SOAP-ENV="http://schemas.xmlsoap.org/soap/envelope/"
 xmlns:xsd="http://www.w3.org/2001/XMLSchema" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <SOAP-ENV:Body>
    <tns:GetView xmlns:tns="urn:siat:landscapes">
      <tns:landscape>SE061</tns:landscape>
      <tns:scenario>CAP209</tns:scenario>
      <tns:style>schematic</tns:style>
      <tns:width>320</tns:width>
      <tns:height>240</tns:height>
    </tns:GetView>
  </SOAP-ENV:Body>
</SOAP-ENV:Envelope>"""


def test_raw_flex_envelope(server):
    r = httpx.post(f"{server.url}/soap", content=FLEX_GETVIEW.encode(),
                   headers={"Content-Type": "text/xml; charset=utf-8", "SOAPAction": '"GetView"'}, timeout=60)
    assert r.status_code == 200, r.text
    import base64
    import re
    b64 = re.search(rb"<tns:GetViewResult>([^<]+)</tns:GetViewResult>", r.content).group(1)
    img = Image.open(io.BytesIO(base64.b64decode(b64)))
    assert img.format == "JPEG" and img.size == (320, 240)


XXE = """<?xml version="1.0"?>
<!DOCTYPE foo [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>
<SOAP-ENV:Envelope xmlns:SOAP-ENV="http://schemas.xmlsoap.org/soap/envelope/"><SOAP-ENV:Body>
<tns:GetGrid xmlns:tns="urn:siat:landscapes"><tns:landscape>&xxe;</tns:landscape>\
<tns:layer>dem</tns:layer></tns:GetGrid>
</SOAP-ENV:Body></SOAP-ENV:Envelope>"""

BILLION_LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>
<SOAP-ENV:Envelope xmlns:SOAP-ENV="http://schemas.xmlsoap.org/soap/envelope/"><SOAP-ENV:Body>&lol2;</SOAP-ENV:Body></SOAP-ENV:Envelope>"""


@pytest.mark.parametrize("body", [XXE, BILLION_LAUGHS, XXE.replace("DOCTYPE", "doctype")])
def test_guard_refuses_doctype_with_client_fault_and_keeps_the_connection(server, body):
    with httpx.Client(base_url=server.url) as c:
        r = c.post("/soap", content=body.encode(), headers={"Content-Type": "text/xml"})
        assert r.status_code == 500  # every fault (SOAP 1.1 section 6.2, WS-I BP R1126)
        assert b"<faultcode>soap11env:Client</faultcode>" in r.content and b"DOCTYPE" in r.content
        assert b"root:" not in r.content
        assert c.get("/healthz").status_code == 200  # same keep-alive connection still works


def test_guard_refuses_oversized_body(server):
    big = b"<x>" + b"a" * (3 << 20) + b"</x>"
    r = httpx.post(f"{server.url}/soap", content=big, headers={"Content-Type": "text/xml"})
    assert r.status_code == 500 and b"over the limit" in r.content and b"Client" in r.content


def test_garbage_is_a_client_fault(server):
    r = httpx.post(f"{server.url}/soap", content=b"this is not xml", headers={"Content-Type": "text/xml"})
    assert r.status_code == 500 and fault_of(r)[0] == "soap11env:Client"


def envelope(operation: str, ns: str = SOAP_ENV) -> str:
    return (f'<?xml version="1.0" encoding="utf-8"?><soapenv:Envelope xmlns:soapenv="{ns}"><soapenv:Body>'
            f'{operation}</soapenv:Body></soapenv:Envelope>')


def fault_of(r: httpx.Response) -> tuple[str, str]:
    import xml.etree.ElementTree as ET
    fault = ET.fromstring(r.content).find(f".//{{{SOAP_ENV}}}Fault")
    return fault.findtext("faultcode"), fault.findtext("faultstring")


TNS = 'xmlns:tns="urn:siat:landscapes"'
UTF16_DOCTYPE = envelope(f"<tns:ListRegions {TNS}/>").replace(
    'encoding="utf-8"?>', 'encoding="utf-16"?><!DOCTYPE x [<!ENTITY a "b">]>')


@pytest.mark.parametrize("body, words", [
    (b"", "empty"),
    (envelope("").encode(), "0 operation elements"),
    (envelope(f"<tns:ListRegions {TNS}/><tns:ListRegions {TNS}/>").encode(), "2 operation elements"),
    (b"<notsoap/>", "SOAP 1.1 Envelope"),
    (UTF16_DOCTYPE.encode("utf-16"), "DOCTYPE"),                  # a DOCTYPE the byte scan can't see
    (UTF16_DOCTYPE.encode("utf-16-le"), "DOCTYPE"),               # nor without a BOM
    (b"\xff\xfe<\x00x", "not well-formed"),
    (envelope(f"<tns:Nope {TNS}/>").encode(), "Nope: no such operation"),
    (envelope(f"<tns:GetView {TNS}><tns:width>64</tns:width></tns:GetView>").encode(), "landscape: required"),
    (envelope(f"<tns:GetView {TNS}><tns:landscape>DE14</tns:landscape>"
              "<tns:width>abc</tns:width></tns:GetView>").encode(), "width: 'abc' is not a valid value"),
    (envelope(f"<tns:GetView {TNS}><tns:landscape>DE14</tns:landscape><tns:width>64</tns:width>"
              "<tns:yaw>1</tns:yaw></tns:GetView>").encode(),
     "yaw: not expected here (elements go in the WSDL's order)"),
    (envelope(f"<tns:CreateLandscape {TNS}><tns:spec>{'[' * 20000}{']' * 20000}</tns:spec>"
              "</tns:CreateLandscape>").encode(), "spec: not a landscape spec: nested too deeply"),
])
def test_anything_but_one_soap_11_operation_is_a_client_fault_in_plain_words(server, body, words):
    with httpx.Client(base_url=server.url, timeout=30) as c:
        r = c.post("/soap", content=body, headers={"Content-Type": "text/xml"})
        assert r.status_code == 500, r.text
        code, text = fault_of(r)
        assert code == "soap11env:Client" and words in text, text
        assert "SCHEMASV" not in text
        assert c.get("/healthz").status_code == 200  # the connection is still good


def test_an_envelope_in_utf_16_is_served(server):
    body = envelope(f"<tns:ListRegions {TNS}/>").replace("utf-8", "utf-16").encode("utf-16")
    r = httpx.post(f"{server.url}/soap", content=body, headers={"Content-Type": "text/xml; charset=utf-16"})
    assert r.status_code == 200 and b"DE14" in r.content


def test_faults_with_http_200_for_flash_player_when_configured(tmp_path):
    from servers import Server
    s = Server(tmp_path, soap_faults_http_200="true").start()
    try:
        r = httpx.post(f"{s.url}/soap",
                       content=envelope(f"<tns:GetGrid {TNS}><tns:landscape>XX</tns:landscape>"
                                        "<tns:layer>dem</tns:layer></tns:GetGrid>").encode(),
                       headers={"Content-Type": "text/xml"})
        assert r.status_code == 200 and fault_of(r)[0] == "soap11env:Client"
        assert "no such landscape" in fault_of(r)[1]
        r = httpx.post(f"{s.url}/soap", content=b"", headers={"Content-Type": "text/xml"})
        assert r.status_code == 200 and "empty" in fault_of(r)[1]
    finally:
        s.stop()
