"""The SOAP 1.1 facade (document/literal, spyne) for the SIAT Flex client, at /soap.

Operations: GetView -> the image as base64Binary (JPEG, or PNG with format=png); GetGrid ->
ESRI ASCII text; ListRegions; CreateLandscape (a spec as JSON text) -> id. Bad input is a Client
fault, trouble on our side a Server fault, with the REST API's messages; every fault goes out
with HTTP 500, as SOAP 1.1 section 6.2 and WS-I Basic Profile R1126 require (suds reads a fault
only so). Flash Player in a browser hands Flex no body of a non-200 answer, so a Flex client
there would see "HTTP request error" instead of the message: SIAT_SOAP_FAULTS_HTTP_200 sends
faults with 200 for it.

SoapGuard stands in front of spyne. It refuses, with a Client fault, a body over the limit and
anything that is not one well-formed SOAP envelope with one operation: any DOCTYPE (XXE, entity
expansion) in any encoding, an empty body or Body. An Envelope of another SOAP version (1.2) is
a VersionMismatch fault (with SOAP 1.2's Upgrade header naming 1.1), a header entry marked
mustUnderstand="1" for this node a MustUnderstand fault: the service understands no header
entries. It parses with a hardened lxml parser (no DTD, no entities, no network) and hands spyne
UTF-8: spyne's own parser would otherwise end such documents in an uncaught 500 or a hung
connection. It also answers ?wsdl itself, with the service address clients should use (see
app.api.common.public_base): spyne caches the first.

Type annotations (xsi:type="xsd:int", as AS3/Flex clients write them) are checked by the schema
validator, which accepts a type derived from the declared one; spyne's own xsi:type lookup
(which knows only the WSDL's types) is off.
"""
from __future__ import annotations

import io
import json
import re
import threading
from xml.sax.saxutils import escape

from lxml import etree
from spyne import (
    Application,
    Array,
    Boolean,
    ByteArray,
    ComplexModel,
    Double,
    Fault,
    Integer,
    ServiceBase,
    Unicode,
    rpc,
)
from spyne.interface.wsdl import Wsdl11
from spyne.protocol.soap import Soap11
from spyne.server.wsgi import WsgiApplication

from engine.errors import EngineError, InputError
from engine.spec import check_spec_bytes
from engine.store import regions

from .api.common import public_base
from .errors import headers_for, soap_faultcode
from .params import view_params

TNS = "urn:siat:landscapes"
ENV = "http://schemas.xmlsoap.org/soap/envelope/"


class Region(ComplexModel):
    __namespace__ = TNS
    id = Unicode
    name = Unicode
    scenarios = Array(Unicode)


def _fault(e: Exception, ctx=None) -> Fault:
    if ctx is not None and isinstance(e, EngineError):  # as REST's 503: when to ask again
        ctx.transport.resp_headers.update(headers_for(e))
    if isinstance(e, EngineError):
        return Fault(faultcode=soap_faultcode(e), faultstring=str(e))
    return Fault(faultcode="Server", faultstring="internal error")


def make_service(store, settings):
    """The spyne service class, bound to ``store``."""

    class SiatLandscapes(ServiceBase):
        # the options added later (poi, background, format) come last: document/literal elements go
        # in the WSDL's order, so the clients written for the first ones keep working
        @rpc(Unicode(min_occurs=1, nillable=False), Unicode, Unicode, Double, Double, Double, Double, Double,
             Integer, Integer, Integer, Boolean, Boolean, Unicode, Unicode, Unicode, Unicode, Boolean,
             _returns=ByteArray)
        def GetView(ctx, landscape, scenario, style, yaw, pitch, distance, aov, roll, width, height, quality,
                    highlight, legend, datetime, poi, background, format, antialias):
            """A perspective view as JPEG or PNG (base64Binary). Camera and options as REST /views
            (deegree3 WPVS): poi "x,y[,z]" landscape-local metres, background hex RRGGBB, format
            jpeg (default) or png, antialias (default true)."""
            given = {"style": style, "yaw": yaw, "pitch": pitch, "distance": distance, "aov": aov,
                     "roll": roll, "width": width, "height": height, "quality": quality,
                     "highlight": highlight, "legend": legend, "datetime": datetime, "poi": poi,
                     "background": background, "format": format or "jpeg", "antialias": antialias}
            try:
                params = view_params(given, settings.max_size)
                data, _, _ = store.view(landscape, scenario or "baseline", params)
                return [data]
            except Exception as e:
                raise _fault(e, ctx) from None

        @rpc(Unicode(min_occurs=1, nillable=False), Unicode(min_occurs=1, nillable=False), _returns=Unicode)
        def GetGrid(ctx, landscape, layer):
            """A grid layer (dem, baseline, <policy>, <policy>-changes, <scenario>-sub) as ESRI ASCII."""
            try:
                data, _, _ = store.grid(landscape, layer, "asc")
                return data.decode("ascii")
            except Exception as e:
                raise _fault(e, ctx) from None

        @rpc(_returns=Array(Region))
        def ListRegions(ctx):
            """The preset regions and their scenarios."""
            return [Region(id=r["id"], name=r["name"], scenarios=r["scenarios"]) for r in regions()]

        @rpc(Unicode(min_occurs=1, nillable=False), _returns=Unicode)
        def CreateLandscape(ctx, spec):
            """Register a landscape spec (JSON text, as POST /api/v1/landscapes); its id."""
            try:
                check_spec_bytes(len(spec.encode("utf-8", "surrogatepass")), "spec")  # as REST's body
                try:
                    data = json.loads(spec)
                except json.JSONDecodeError as e:
                    raise InputError(("spec", f"not valid JSON: {e}")) from None
                except RecursionError:
                    raise InputError(("spec", "not a landscape spec: nested too deeply")) from None
                if not isinstance(data, dict):
                    raise InputError(("spec", "must be a JSON object"))
                return store.create(data)
            except Exception as e:
                raise _fault(e, ctx) from None

    return SiatLandscapes


def make_soap_app(store, settings):
    app = Application([make_service(store, settings)], tns=TNS, name="SiatLandscapes",
                      in_protocol=Soap11(validator="lxml", parse_xsi_type=False), out_protocol=Soap11())
    return SoapGuard(WsgiApplication(app), app, settings)


SOAP12_ENV = "http://www.w3.org/2003/05/soap-envelope"
#: SOAP 1.2 Appendix A: a SOAP 1.1 node's VersionMismatch names the envelope it supports.
UPGRADE = (f'<soap11env:Header><upg:Upgrade xmlns:upg="{SOAP12_ENV}"><upg:SupportedEnvelope '
           f'qname="ns1:Envelope" xmlns:ns1="{ENV}"/></upg:Upgrade></soap11env:Header>')
#: A header entry is for this node without an actor, or with SOAP 1.1's "next" actor.
NEXT_ACTOR = "http://schemas.xmlsoap.org/soap/actor/next"
FAULT_STATUS = "500 Internal Server Error"  # every fault (SOAP 1.1 section 6.2, WS-I BP R1126)


def fault_envelope(code: str, message: str) -> bytes:
    header = UPGRADE if code == "VersionMismatch" else ""
    return (f"<?xml version='1.0' encoding='UTF-8'?>\n<soap11env:Envelope xmlns:soap11env=\"{ENV}\">"
            f"{header}<soap11env:Body><soap11env:Fault><faultcode>soap11env:{code}</faultcode>"
            f"<faultstring>{escape(message)}</faultstring></soap11env:Fault></soap11env:Body>"
            f"</soap11env:Envelope>").encode()


class SoapGuard:
    """WSGI middleware in front of spyne: size and DOCTYPE guard, per-address WSDL."""

    def __init__(self, wsgi, spyne_app, settings):
        self.wsgi, self.spyne_app, self.settings = wsgi, spyne_app, settings
        self._wsdl: dict[str, bytes] = {}
        self._lock = threading.Lock()

    def __call__(self, environ, start_response):
        method = environ.get("REQUEST_METHOD")
        if method == "GET" and environ.get("QUERY_STRING", "").lower().startswith("wsdl"):
            body = self.wsdl(self.address(environ))
            start_response("200 OK", [("Content-Type", "text/xml; charset=utf-8"),
                                      ("Content-Length", str(len(body)))])
            return [body]
        if method == "POST":
            limit = self.settings.soap_max_body_bytes
            try:
                declared = int(environ.get("CONTENT_LENGTH") or 0)
            except ValueError:
                declared = 0
            if declared > limit:
                return self.refuse(start_response,
                                   ("Client", f"request body: {declared} bytes is over the limit of {limit}"))
            body = environ["wsgi.input"].read(limit + 1)
            if len(body) > limit:
                return self.refuse(start_response,
                                   ("Client", f"request body: over the limit of {limit} bytes"))
            problem, body = screen(body)
            if problem:
                return self.refuse(start_response, problem)
            environ["wsgi.input"] = io.BytesIO(body)
            environ["CONTENT_LENGTH"] = str(len(body))
            environ["CONTENT_TYPE"] = "text/xml; charset=utf-8"
        return self.faults_in_words(environ, start_response)

    def faults_in_words(self, environ, start_response):
        """spyne's faults (HTTP 500) with a schema validator's Client fault in the REST API's
        words, and with HTTP 200 where SIAT_SOAP_FAULTS_HTTP_200 says so."""
        held = {}

        def hold(status, headers, exc_info=None):
            held["status"], held["headers"] = status, headers
            if not status.startswith("500"):
                return start_response(status, headers, exc_info)
            return lambda data: None

        chunks = self.wsgi(environ, hold)
        if not held.get("status", "").startswith("500"):
            return chunks
        try:
            body = b"".join(chunks)
        finally:
            getattr(chunks, "close", lambda: None)()
        client = b"<faultcode>soap11env:Client" in body
        if client:
            body, headers = readable_schema_fault(body, held["headers"])
        else:
            headers = held["headers"]
        start_response(self.fault_status(), headers)
        return [body]

    def fault_status(self) -> str:
        return "200 OK" if self.settings.soap_faults_http_200 else FAULT_STATUS

    def refuse(self, start_response, problem: tuple[str, str]):
        body = fault_envelope(*problem)
        start_response(self.fault_status(), [("Content-Type", "text/xml; charset=utf-8"),
                                             ("Content-Length", str(len(body)))])
        return [body]

    def address(self, environ) -> str:
        def header(name: str) -> str | None:
            return environ.get("HTTP_" + name.upper().replace("-", "_"))

        base = public_base(self.settings.public_url, header,
                           environ.get("wsgi.url_scheme", "http"), environ.get("HTTP_HOST"))
        return base + (environ.get("SCRIPT_NAME") or "/soap")

    def wsdl(self, url: str) -> bytes:
        with self._lock:
            if url not in self._wsdl:
                if len(self._wsdl) > 64:  # addresses are few; never let them pile up
                    self._wsdl.clear()
                doc = Wsdl11(self.spyne_app.interface)
                doc.build_interface_document(url)
                self._wsdl[url] = doc.get_interface_document()
            return self._wsdl[url]


def screen(body: bytes) -> tuple[tuple[str, str] | None, bytes]:
    """((faultcode, why) if the body is refused, else None; the body as UTF-8). One well-formed
    SOAP 1.1 envelope holding one operation, no header entry it must understand; no DOCTYPE in
    any encoding; parsed without DTDs, entities or network."""
    if not body.strip():
        return ("Client", "request body: empty; a SOAP 1.1 Envelope is expected"), body
    if b"<!doctype" in body.lower():
        return ("Client", _NO_DOCTYPE), body
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False)
    try:
        root = etree.fromstring(body, parser)
    except etree.XMLSyntaxError as e:
        why = _short(getattr(e, "msg", None) or str(e))
        return ("Client", f"request body: not well-formed XML ({why})"), body
    info = root.getroottree().docinfo
    if info.doctype or info.internalDTD is not None:
        return ("Client", _NO_DOCTYPE), body
    if root.tag != f"{{{ENV}}}Envelope":
        qname = etree.QName(root)
        if qname.localname == "Envelope":  # SOAP 1.1 section 4.4.1 (SOAP 1.2 Appendix A)
            version = ("SOAP 1.2" if qname.namespace == SOAP12_ENV
                       else f"namespace {_short(str(qname.namespace))}")
            why = f"the Envelope is {version}; this service speaks SOAP 1.1 ({ENV})"
            return ("VersionMismatch", why), body
        return ("Client", f"request body: the root element is {_short(str(root.tag))}; "
                          f"a SOAP 1.1 Envelope ({ENV}) is expected"), body
    for entry in root.iterfind(f"{{{ENV}}}Header/*"):
        if (entry.get(f"{{{ENV}}}mustUnderstand", "0").strip() in ("1", "true")
                and entry.get(f"{{{ENV}}}actor", NEXT_ACTOR) == NEXT_ACTOR):
            return ("MustUnderstand", f"header entry {_short(str(entry.tag))} is marked mustUnderstand; "
                                      "this service understands no header entries"), body
    soap_body = root.find(f"{{{ENV}}}Body")
    if soap_body is None:
        return ("Client", "SOAP Envelope: no Body"), body
    operations = [child for child in soap_body if isinstance(child.tag, str)]
    if len(operations) != 1:
        return ("Client", f"SOAP Body: {len(operations)} operation elements; exactly one is expected"), body
    if (info.encoding or "").lower().replace("-", "") != "utf8":
        body = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    return None, body


_NO_DOCTYPE = "request body: XML with a DOCTYPE is not accepted (no DTDs, no entities)"

#: libxml2's schema message, as spyne passes it on: ":1:0:ERROR:SCHEMASV:...: Element '{ns}name': rule"
_SCHEMA_ERROR = re.compile(r"^:\d+:\d+:ERROR:SCHEMASV:\w+: Element '(?:\{[^}]*\})?([^']+)'"
                           r"(?:, attribute '[^']*')?: (.*)$", re.S)


def readable_schema_fault(body: bytes, headers: list) -> tuple[bytes, list]:
    """A Client fault from spyne's schema validation, in the REST API's words: 'width: ...'
    (the field, then the rule), the value cut short; other faults as they are."""
    try:
        fault = etree.fromstring(body).find(f".//{{{ENV}}}Fault")
        text = fault.findtext("faultstring") if fault is not None else None
    except etree.XMLSyntaxError:
        return body, headers
    match = _SCHEMA_ERROR.match(text or "")
    if not match:
        return body, headers
    field, rule = match.groups()
    rule = rule.strip().rstrip(".")
    if rule.startswith("No matching global declaration"):  # the operation element
        return _replace_fault(f"{field}: no such operation; operations are "
                              "GetView, GetGrid, ListRegions, CreateLandscape", headers)
    missing = re.match(r"This element is not expected\. Expected is \( (?:\{[^}]*\})?(\w+) \)", rule)
    if missing:  # spyne's words for a required element left out
        field, rule = missing.group(1), f"required (found {field} in its place)"
    if rule.startswith("This element is not expected"):  # document/literal: a sequence, in order
        rule = "not expected here (elements go in the WSDL's order). " + rule.partition(". ")[2]
    rule = re.sub(r"\{[^}]*\}", "", rule)
    value = re.match(r"'([^']*)'(.*)", rule, re.S)
    if value and len(value.group(1)) > 40:
        rule = f"'{value.group(1)[:40]}...'{value.group(2)}"
    return _replace_fault(f"{field}: {rule}", headers)


def _replace_fault(message: str, headers: list) -> tuple[bytes, list]:
    new = fault_envelope("Client", message)
    return new, [(k, str(len(new)) if k.lower() == "content-length" else v) for k, v in headers]


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else text[:limit] + "..."
