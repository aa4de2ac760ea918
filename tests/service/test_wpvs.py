"""The OGC face: capabilities an OGC client recognises, GetView with deegree3's keys."""
import io
import xml.etree.ElementTree as ET

import pytest
from PIL import Image

OWS = "{http://www.opengis.net/ows/1.1}"
WPVS = "{http://www.opengis.net/wpvs/1.0.0-pre}"  # as deegree3 writes and reads it


def test_capabilities_list_datasets_styles_formats(client):
    r = client.get("/wpvs", params={"service": "WPVS", "request": "GetCapabilities"})
    assert r.status_code == 200 and "xml" in r.headers["content-type"]
    root = ET.fromstring(r.content)
    assert root.tag == f"{WPVS}Capabilities"
    assert root.find(f"{OWS}ServiceIdentification/{OWS}ServiceType").text == "WPVS"
    ops = {o.get("name") for o in root.iter(f"{OWS}Operation")}
    assert ops == {"GetCapabilities", "GetView"}
    ids = {d.find(f"{OWS}Identifier").text for d in root.iter(f"{WPVS}Dataset")
           if d.find(f"{OWS}Identifier") is not None}
    assert {"DE14:baseline", "DE14:CAP209", "SE061:CAP219"} <= ids
    formats = {f.text for f in root.iter(f"{WPVS}OutputFormat")}
    assert formats == {"image/jpeg", "image/png"}
    styles = {s.find(f"{OWS}Identifier").text for s in root.iter(f"{WPVS}Style")}
    assert styles == {"realistic", "schematic"}


def test_getview_deegree_keys_case_insensitive(client):
    params = {"SERVICE": "WPVS", "REQUEST": "GetView", "VERSION": "1.0.0", "DATASETS": "DE14:CAP209",
              "STYLES": "schematic", "POI": "2570,2570,500", "YAW": "45", "PITCH": "30", "DISTANCE": "3000",
              "AOV": "60", "ROLL": "0", "WIDTH": "240", "HEIGHT": "180", "OUTPUTFORMAT": "image/png",
              "BACKGROUNDCOLOR": "0x87CEEB", "QUALITY": "0.9", "DATETIME": "2025-06-21T12:00:00"}
    r = client.get("/wpvs", params=params)
    assert r.status_code == 200, r.text
    img = Image.open(io.BytesIO(r.content))
    assert img.format == "PNG" and img.size == (240, 180)
    lower = client.get("/wpvs", params={k.lower(): v for k, v in params.items()})
    assert lower.content == r.content


@pytest.mark.parametrize("kvp, name, query", [
    ({"DATASETS": "SE061:CAP219", "STYLES": "realistic", "POI": "2000,3100", "YAW": "300", "PITCH": "15",
      "DISTANCE": "1800", "AOV": "40", "ROLL": "-3", "WIDTH": "288", "HEIGHT": "216",
      "OUTPUTFORMAT": "image/png", "BACKGROUNDCOLOR": "0x336699", "DATETIME": "2025-08-10T08:00:00"},
     "CAP219.png", {"style": "realistic", "poi": "2000,3100", "yaw": "300", "pitch": "15", "distance": "1800",
                    "aov": "40", "roll": "-3", "width": "288", "height": "216", "background": "#336699",
                    "datetime": "2025-08-10T08:00:00"}),
    ({"DATASETS": "RO024", "STYLES": "schematic", "WIDTH": "200", "HEIGHT": "150", "QUALITY": "0.7",
      "ANTIALIAS": "false"},
     "baseline.jpg", {"style": "schematic", "width": "200", "height": "150", "quality": "70",
                      "antialias": "false"}),
])
def test_getview_is_the_view_rest_gives(client, kvp, name, query):
    """deegree3's keys map onto the view REST's query names: the view WPVS rendered is a hit
    for REST, the same bytes under the same ETag."""
    wpvs = client.get("/wpvs", params={"SERVICE": "WPVS", "REQUEST": "GetView", **kvp})
    assert wpvs.status_code == 200, wpvs.text
    rest = client.get(f"/api/v1/landscapes/{kvp['DATASETS'].partition(':')[0]}/views/{name}", params=query)
    assert rest.status_code == 200 and rest.headers["x-cache"] == "HIT"
    assert rest.content == wpvs.content and rest.headers["etag"] == wpvs.headers["etag"]


def test_getview_poi_in_etrs89_laea(client):
    report = client.get("/api/v1/landscapes/DE14").json()
    x, y = report["xllcorner"] + 2570, report["yllcorner"] + 2570
    common = {"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "WIDTH": "160", "HEIGHT": "120",
              "OUTPUTFORMAT": "image/png"}
    a = client.get("/wpvs", params={**common, "CRS": "EPSG:3035", "POI": f"{x},{y},500"}).content
    b = client.get("/wpvs", params={**common, "POI": "2570,2570,500"}).content
    assert a == b


@pytest.mark.parametrize("params, code, locator", [
    ({"REQUEST": "GetCapabilities"}, "MissingParameterValue", "SERVICE"),
    ({"SERVICE": "WMS", "REQUEST": "GetCapabilities"}, "InvalidParameterValue", "SERVICE"),
    ({"SERVICE": "WPVS", "REQUEST": "GetMap"}, "OperationNotSupported", "REQUEST"),
    ({"SERVICE": "WPVS", "REQUEST": "GetView"}, "MissingParameterValue", "DATASETS"),
    ({"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "YAW": "north"},
     "InvalidParameterValue", "YAW"),
    ({"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "PITCH": "120"},
     "InvalidParameterValue", "PITCH"),
    ({"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "OUTPUTFORMAT": "image/gif"},
     "InvalidParameterValue", "OUTPUTFORMAT"),
    ({"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "BACKGROUNDCOLOR": "red"},
     "InvalidParameterValue", "BACKGROUNDCOLOR"),
    ({"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "POI": "1,2,3", "CRS": "EPSG:4326"},
     "InvalidCRS", "CRS"),
])
def test_errors_are_exception_reports(client, params, code, locator):
    r = client.get("/wpvs", params=params)
    assert r.status_code == 400
    root = ET.fromstring(r.content)
    assert root.tag == f"{OWS}ExceptionReport"
    ex = root.find(f"{OWS}Exception")
    assert ex.get("exceptionCode") == code and ex.get("locator") == locator
    assert ex.find(f"{OWS}ExceptionText").text


def test_unknown_dataset_is_404_exception_report(client):
    r = client.get("/wpvs", params={"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "XX9:baseline"})
    assert r.status_code == 404 and b"ExceptionReport" in r.content


@pytest.mark.parametrize("headers, base", [
    ({"X-Forwarded-Proto": "https", "X-Forwarded-Host": "maps.example.org", "X-Forwarded-Prefix": "/siat"},
     "https://maps.example.org/siat"),
    ({"Forwarded": 'for=192.0.2.1;proto=https;host="maps.example.org"'}, "https://maps.example.org"),
    ({"X-Forwarded-Proto": "gopher", "X-Forwarded-Host": 'evil"><x'}, None),  # ignored: not a scheme or host
])
def test_capabilities_and_wsdl_give_the_address_clients_use_behind_a_proxy(client, server, headers, base):
    base = base or server.url
    caps = client.get("/wpvs", params={"SERVICE": "WPVS", "REQUEST": "GetCapabilities"}, headers=headers)
    hrefs = {e.get("{http://www.w3.org/1999/xlink}href")
             for e in ET.fromstring(caps.content).iter(f"{OWS}Get")}
    assert hrefs == {f"{base}/wpvs?"}
    wsdl = client.get("/soap?wsdl", headers=headers).text
    assert f'location="{base}/soap"' in wsdl


def test_unknown_dataset_or_scenario_has_the_datasets_locator(client):
    for datasets in ("XX9:baseline", "DE14:NOPE"):
        r = client.get("/wpvs", params={"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": datasets})
        assert r.status_code == 404
        assert ET.fromstring(r.content).find(f"{OWS}Exception").get("locator") == "DATASETS"


@pytest.mark.parametrize("params, code, locator", [
    ({"REQUEST": "GetCapabilities", "ACCEPTVERSIONS": "2.0.0"}, "VersionNegotiationFailed", "ACCEPTVERSIONS"),
    ({"REQUEST": "GetView", "DATASETS": "DE14,MT00"}, "InvalidParameterValue", "DATASETS"),
])
def test_what_the_service_cannot_do_is_said_not_ignored(client, params, code, locator):
    r = client.get("/wpvs", params={"SERVICE": "WPVS", **params})
    assert r.status_code == 400
    ex = ET.fromstring(r.content).find(f"{OWS}Exception")
    assert ex.get("exceptionCode") == code and ex.get("locator") == locator


def test_capabilities_accepting_1_0_0_among_others(client):
    r = client.get("/wpvs", params={"SERVICE": "WPVS", "REQUEST": "GetCapabilities",
                                    "ACCEPTVERSIONS": "2.0.0,1.0.0"})
    assert r.status_code == 200 and ET.fromstring(r.content).tag == f"{WPVS}Capabilities"


# --- deegree3's own client ------------------------------------------------------------------
# org.deegree.protocol.wpvs.client.WPVSClient (deegree3 3.6) builds its namespace context from
# the prefixes the capabilities' root declares, then evaluates these XPaths; WPVSStressTest
# appends its KVP to getAddress(GetView) and always sends STYLES=default.

def deegree_client(client):
    from lxml import etree
    root = etree.fromstring(client.get("/wpvs",
                                       params={"SERVICE": "WPVS", "REQUEST": "GetCapabilities"}).content)
    ns = {k: v for k, v in root.nsmap.items() if k}  # getAllDeclaredNamespaces() of the root element

    def datasets():  # getQueryableDatasets()
        return [n for d in root.xpath("//wpvs:Dataset[@queryable='true']", namespaces=ns)
                for n in d.xpath("wpvs:Name/text()", namespaces=ns)]

    def elevation_models():  # getElevationModels()
        return [n for d in root.xpath("//wpvs:ElevationModel", namespaces=ns)
                for n in d.xpath("wpvs:Name/text()", namespaces=ns)]

    def address(request):  # getAddress(request, get=true)
        if not root.xpath(f"//ows:Operation[@name='{request}']", namespaces=ns):
            return None
        found = root.xpath(f'//ows:Operation[@name="{request}"]/ows:DCP/ows:HTTP/ows:Get/@xlink:href',
                           namespaces=ns)
        return str(found[0]) if found else None

    return ns, datasets, elevation_models, address


def test_deegree_client_finds_datasets_elevation_models_and_the_address(client, server):
    ns, datasets, elevation_models, address = deegree_client(client)
    assert ns["wpvs"] == "http://www.opengis.net/wpvs/1.0.0-pre" and "ows" in ns and "xlink" in ns
    assert {"DE14:baseline", "DE14:CAP209", "SE061:CAP219", "MT00:CAP219"} <= set(datasets())
    assert {"RO024", "MT00", "DE14", "SE061"} <= set(elevation_models())
    assert address("GetView") == f"{server.url}/wpvs?" and address("GetDescription") is None


def test_deegree_stress_test_request_renders(client):
    """The URL WPVSStressTest builds (its fixed parts; one dataset, a real POI and CRS)."""
    _, datasets, elevation_models, address = deegree_client(client)
    report = client.get("/api/v1/landscapes/SE061").json()
    x, y = report["xllcorner"] + 2000, report["yllcorner"] + 2500
    url = (address("GetView") + "service=WPVS&request=GetView"
           f"&BOUNDINGBOX={x - 1000},{y - 1000},{x + 1000},{y + 1000}&DATASETS=SE061:CAP209"
           "&ELEVATIONMODEL=SE061&PITCH=-12&YAW=-1351962741&ROLL=987654321&AOV=60&FARCLIPPINGPLANE=10000"
           "&WIDTH=160&HEIGHT=120&SCALE=1&STYLES=default&DATETIME=2007-03-21T12:00:00&EXCEPTIONFORMAT=INIMAGE"
           f"&VERSION=1.0.0&OUTPUTFORMAT=image/png&POI={x:.0f},{y:.0f},300&CRS=EPSG:3035&DISTANCE=800")
    assert "SE061:CAP209" in datasets() and "SE061" in elevation_models()
    r = client.get(url)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png", r.text
    assert Image.open(io.BytesIO(r.content)).size == (160, 120)
    default = client.get(url.replace("STYLES=default", "STYLES=realistic"))
    assert default.content == r.content


def test_posted_landscapes_are_listed(client):
    nine = dict.fromkeys(["artificial_surfaces", "arable_land", "permanent_crops", "pastures", "forest",
                          "shrubs_herbaceous", "semi_natural_vegetation", "open_spaces", "water_bodies"], 0.0)
    spec = {"region": "WPVSP", "n": 5, "elevation": {"hills": 1},
            "scenarios": {"baseline": {**nine, "forest": 0.6, "arable_land": 0.4},
                          "GREEN": {**nine, "forest": 0.5, "pastures": 0.5}}}
    ident = client.post("/api/v1/landscapes", json=spec).json()["id"]
    _, datasets, elevation_models, _ = deegree_client(client)
    assert {f"{ident}:baseline", f"{ident}:GREEN"} <= set(datasets()) and ident in elevation_models()


GETVIEW = {"SERVICE": "WPVS", "REQUEST": "GetView", "DATASETS": "DE14", "WIDTH": "64", "HEIGHT": "48"}


@pytest.mark.parametrize("key, value", [
    ("WIDTH", "NaN"), ("WIDTH", "inf"), ("HEIGHT", "-inf"), ("YAW", "nan"), ("PITCH", "Infinity"),
    ("DISTANCE", "nan"), ("AOV", "inf"), ("ROLL", "-nan"), ("QUALITY", "nan"), ("WIDTH", "12.5"),
    ("WIDTH", "1e9"), ("DISTANCE", "-5"), ("AOV", "180"), ("POI", "1,2,nan"), ("POI", "a,b"),
    ("STYLES", "fancy"), ("DATETIME", "yesterday"), ("QUALITY", "0"), ("VERSION", "2.0.0"),
    ("BOUNDINGBOX", "1,2,3"), ("BOUNDINGBOX", "5,5,1,1"), ("ELEVATIONMODEL", "SE061"), ("SCALE", "0.5"),
    ("SCALE", "nan"), ("FARCLIPPINGPLANE", "-1"), ("BACKGROUND", "cirrus"), ("TRANSPARENT", "maybe"),
    ("TRANSPARENT", "true"), ("EXCEPTIONFORMAT", "text/html"), ("CRS", "null"),
])
def test_every_bad_value_is_an_exception_report_with_its_locator(client, key, value):
    params = {**GETVIEW, key: value}
    if key == "CRS":
        params["POI"] = "2570,2570,400"
    r = client.get("/wpvs", params=params)
    assert r.status_code == 400 and r.headers["content-type"].startswith("application/vnd.ogc.se_xml"), r.text
    ex = ET.fromstring(r.content).find(f"{OWS}Exception")
    assert ex.get("locator") == key, r.text
    assert ex.get("exceptionCode") in ("InvalidParameterValue", "InvalidCRS")
    assert key in ex.find(f"{OWS}ExceptionText").text or key.lower() in ex.find(f"{OWS}ExceptionText").text


def test_the_width_nan_message_says_finite(client):
    r = client.get("/wpvs", params={**GETVIEW, "WIDTH": "NaN"})
    assert "must be a finite number" in ET.fromstring(r.content).find(
        f"{OWS}Exception/{OWS}ExceptionText").text
