"""SOAP conformance as clients no one here wrote meet it: suds-community and zeep on every
operation, each reading a fault; xsi:type annotations (AS3/Flex); a SOAP 1.2 envelope; a header
entry marked mustUnderstand; GetView's poi, background and PNG options."""

import base64
import io
import json
import xml.etree.ElementTree as ET

import httpx
import pytest
import zeep
from PIL import Image
from suds import WebFault
from suds.client import Client as SudsClient

SOAP_ENV = "http://schemas.xmlsoap.org/soap/envelope/"
SOAP12_ENV = "http://www.w3.org/2003/05/soap-envelope"
SPEC = {
    "region": "SOAPC",
    "n": 5,
    "elevation": {"hills": 1},
    "scenarios": {
        "baseline": {
            "arable_land": 60,
            "forest": 40,
            "pastures": 0,
            "artificial_surfaces": 0,
            "permanent_crops": 0,
            "open_spaces": 0,
            "water_bodies": 0,
            "semi_natural_vegetation": 0,
            "shrubs_herbaceous": 0,
        }
    },
}


@pytest.fixture(scope="module")
def suds(server):
    return SudsClient(f"{server.url}/soap?wsdl", cache=None)


@pytest.fixture(scope="module")
def zeep_client(server):
    return zeep.Client(f"{server.url}/soap?wsdl")


def test_suds_on_every_operation(suds, client):
    regions = suds.service.ListRegions()
    assert {r.id for r in regions.Region} == {"RO024", "MT00", "DE14", "SE061"}
    text = suds.service.GetGrid("MT00", "CAP209-changes")
    assert text == client.get("/api/v1/landscapes/MT00/grids/CAP209-changes.asc").text
    ident = suds.service.CreateLandscape(json.dumps(SPEC))
    assert client.get(f"/api/v1/landscapes/{ident}").json()["shape"] == [33, 33]
    data = base64.b64decode(suds.service.GetView(landscape="DE14", scenario="CAP209", width=96, height=64))
    img = Image.open(io.BytesIO(data))
    assert img.format == "JPEG" and img.size == (96, 64)


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda s: s.service.GetGrid("NOPE", "dem"), "no such landscape"),
        (lambda s: s.service.GetView(landscape="DE14", pitch=100.0), "pitch"),
        (lambda s: s.service.CreateLandscape("{not json"), "spec: not valid JSON"),
    ],
)
def test_suds_reads_a_fault(suds, call, words):
    """suds-community hands a fault to the caller only with HTTP 500 (as SOAP 1.1 6.2 says); a
    400 would be Exception((400, 'Bad Request')) with the message lost."""
    with pytest.raises(WebFault) as e:
        call(suds)
    assert e.value.fault.faultcode == "soap11env:Client" and words in e.value.fault.faultstring


def test_zeep_on_every_operation(zeep_client, client):
    s = zeep_client.service
    assert [r.id for r in s.ListRegions()] == ["RO024", "MT00", "DE14", "SE061"]
    assert (
        s.GetGrid(landscape="SE061", layer="baseline-sub")
        == client.get("/api/v1/landscapes/SE061/grids/baseline-sub.asc").text
    )
    ident = s.CreateLandscape(spec=json.dumps(SPEC))
    assert ident == client.post("/api/v1/landscapes", json=SPEC).json()["id"]
    img = Image.open(io.BytesIO(s.GetView(landscape=ident, width=64, height=48)))
    assert img.format == "JPEG" and img.size == (64, 48)
    with pytest.raises(zeep.exceptions.Fault) as e:
        s.GetGrid(landscape="DE14", layer="nope")
    assert e.value.code == "soap11env:Client" and "no such layer" in e.value.message


def test_getview_poi_background_png_as_rest(zeep_client, client):
    """The options REST has, through the same app.params.view_params: the same bytes."""
    query = {"poi": "2000,2400,450", "background": "#203040", "width": 120, "height": 90, "yaw": 30}
    data = zeep_client.service.GetView(
        landscape="DE14",
        scenario="CAP219",
        yaw=30.0,
        width=120,
        height=90,
        poi="2000,2400,450",
        background="#203040",
        format="png",
    )
    rest = client.get("/api/v1/landscapes/DE14/views/CAP219.png", params=query)
    assert rest.status_code == 200 and data == rest.content
    assert Image.open(io.BytesIO(data)).format == "PNG"
    default = zeep_client.service.GetView(
        landscape="DE14", scenario="CAP219", yaw=30.0, width=120, height=90, format="png"
    )
    assert default != data  # the POI and the sky did change the view


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"poi": "1,2,3,4"}, "poi"),
        ({"background": "sky"}, "background"),
        ({"format": "gif"}, "format"),
        ({"pitch": float("nan")}, "pitch"),
    ],
)
def test_getview_bad_options_are_client_faults_naming_the_field(zeep_client, kwargs, field):
    with pytest.raises(zeep.exceptions.Fault) as e:
        zeep_client.service.GetView(landscape="DE14", width=32, height=32, **kwargs)
    assert e.value.code == "soap11env:Client" and e.value.message.startswith(field), e.value.message


def envelope(body: str, header: str = "", ns: str = SOAP_ENV) -> bytes:
    return (
        f'<?xml version="1.0" encoding="utf-8"?><s:Envelope xmlns:s="{ns}" '
        'xmlns:xsd="http://www.w3.org/2001/XMLSchema" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">'
        f"{header}<s:Body>{body}</s:Body></s:Envelope>"
    ).encode()


def post(server, body: bytes) -> tuple[int, ET.Element]:
    r = httpx.post(
        f"{server.url}/soap",
        content=body,
        timeout=60,
        headers={"Content-Type": "text/xml; charset=utf-8", "SOAPAction": '""'},
    )
    return r.status_code, ET.fromstring(r.content)


def fault(root: ET.Element) -> tuple[str, str]:
    f = root.find(f".//{{{SOAP_ENV}}}Fault")
    return f.findtext("faultcode"), f.findtext("faultstring")


TYPED_GETVIEW = (
    '<tns:GetView xmlns:tns="urn:siat:landscapes"><tns:landscape xsi:type="xsd:string">SE061'
    '</tns:landscape><tns:yaw xsi:type="xsd:double">10</tns:yaw><tns:width xsi:type="xsd:int">64'
    '</tns:width><tns:height xsi:type="xsd:int">48</tns:height><tns:legend xsi:type="xsd:boolean">'
    "true</tns:legend></tns:GetView>"
)


def test_xsi_type_annotations_are_accepted(server):
    """AS3/Flex SOAP encoders annotate every value; xsd:int is derived from the declared
    xsd:integer, so the schema admits it."""
    status, root = post(server, envelope(TYPED_GETVIEW))
    assert status == 200
    data = base64.b64decode(root.find(".//{urn:siat:landscapes}GetViewResult").text)
    assert Image.open(io.BytesIO(data)).size == (64, 48)


def test_an_xsi_type_that_does_not_fit_is_a_client_fault(server):
    status, root = post(
        server, envelope(TYPED_GETVIEW.replace('xsi:type="xsd:int">64', 'xsi:type="xsd:date">64'))
    )
    code, text = fault(root)
    assert status == 500 and code == "soap11env:Client" and text.startswith("width:"), text


def test_a_soap_12_envelope_is_a_version_mismatch(server):
    """SOAP 1.1 section 4.4.1; SOAP 1.2 Appendix A: a 1.1 fault, with the Upgrade header
    naming the envelope this node supports."""
    status, root = post(server, envelope('<tns:ListRegions xmlns:tns="urn:siat:landscapes"/>', ns=SOAP12_ENV))
    code, text = fault(root)
    assert status == 500 and code == "soap11env:VersionMismatch" and "SOAP 1.2" in text
    supported = root.find(f"{{{SOAP_ENV}}}Header/{{{SOAP12_ENV}}}Upgrade/{{{SOAP12_ENV}}}SupportedEnvelope")
    assert supported is not None and supported.get("qname") == "ns1:Envelope"


@pytest.mark.parametrize(
    "attrs, understood",
    [
        ('s:mustUnderstand="1"', False),
        ('s:mustUnderstand="1" s:actor="http://schemas.xmlsoap.org/soap/actor/next"', False),
        ('s:mustUnderstand="0"', True),
        ('s:mustUnderstand="1" s:actor="urn:some:other:node"', True),  # not for this node
        ("", True),
    ],
)
def test_a_header_entry_it_must_understand_is_a_mustunderstand_fault(server, attrs, understood):
    header = (
        f'<s:Header><wsse:Security xmlns:wsse="urn:example:security" {attrs}>x</wsse:Security></s:Header>'
    )
    status, root = post(server, envelope('<tns:ListRegions xmlns:tns="urn:siat:landscapes"/>', header))
    if understood:
        assert status == 200 and root.find(f".//{{{SOAP_ENV}}}Fault") is None
    else:
        code, text = fault(root)
        assert status == 500 and code == "soap11env:MustUnderstand" and "Security" in text
