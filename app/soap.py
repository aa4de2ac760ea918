"""The SOAP 1.1 facade (document/literal, spyne) for the SIAT Flex client, at /soap.

Operations: GetView -> the image as base64Binary; GetGrid -> ESRI ASCII text; ListRegions;
CreateLandscape (a spec as JSON text) -> id. Bad input is a Client fault (HTTP 400), trouble on
our side a Server fault (HTTP 500), with the REST API's messages. SOAP 1.1 would send 500 for
both; zeep reads either, and the Flex player sees no body of a non-200 answer anyway.

SoapGuard stands in front of spyne: a body over the limit or any XML with a DOCTYPE (XXE,
entity expansion) is refused with a Client fault before a parser sees it (spyne's lxml
validator would otherwise end in an uncaught 500 and a reset connection). It also answers
?wsdl itself, with the service address clients should use (settings.public_url, else the
request's X-Forwarded-Proto/-Host, else its Host): spyne caches the first URL it saw.
"""
from __future__ import annotations

import io
import json
import threading
from xml.sax.saxutils import escape

from spyne import Application, Array, Boolean, ByteArray, ComplexModel, Double, Fault, Integer, ServiceBase, Unicode, rpc
from spyne.interface.wsdl import Wsdl11
from spyne.protocol.soap import Soap11
from spyne.server.wsgi import WsgiApplication

from engine.errors import EngineError, InputError
from engine.store import regions

from .errors import soap_faultcode

TNS = "urn:siat:landscapes"
ENV = "http://schemas.xmlsoap.org/soap/envelope/"


class Region(ComplexModel):
    __namespace__ = TNS
    id = Unicode
    name = Unicode
    scenarios = Array(Unicode)


def _fault(e: Exception) -> Fault:
    if isinstance(e, EngineError):
        return Fault(faultcode=soap_faultcode(e), faultstring=str(e))
    return Fault(faultcode="Server", faultstring="internal error")


def make_service(store, settings):
    """The spyne service class, bound to ``store``."""

    class SiatLandscapes(ServiceBase):
        @rpc(Unicode(min_occurs=1, nillable=False), Unicode, Unicode, Double, Double, Double, Double, Double,
             Integer, Integer, Integer, Boolean, Boolean, Unicode, _returns=ByteArray)
        def GetView(ctx, landscape, scenario, style, yaw, pitch, distance, aov, roll, width, height, quality,
                    highlight, legend, datetime):
            """A perspective view as JPEG (base64Binary). Camera as REST /views (deegree3 WPVS)."""
            given = {"style": style, "yaw": yaw, "pitch": pitch, "distance": distance, "aov": aov,
                     "roll": roll, "width": width, "height": height, "quality": quality,
                     "highlight": highlight, "legend": legend, "datetime": datetime, "format": "jpeg"}
            try:
                from engine.render import ViewParams
                given = {k: v for k, v in given.items() if v is not None}
                limit = settings.max_size
                for f in ("width", "height"):
                    if given.get(f, 0) > limit:
                        raise InputError((f, f"must be <= {limit} px on this service"))
                data, _, _ = store.view(landscape, scenario or "baseline", ViewParams.parse(given))
                return [data]
            except Exception as e:
                raise _fault(e) from None

        @rpc(Unicode(min_occurs=1, nillable=False), Unicode(min_occurs=1, nillable=False), _returns=Unicode)
        def GetGrid(ctx, landscape, layer):
            """A grid layer (dem, baseline, <policy>, <policy>-changes, <scenario>-sub) as ESRI ASCII."""
            try:
                data, _, _ = store.grid(landscape, layer, "asc")
                return data.decode("ascii")
            except Exception as e:
                raise _fault(e) from None

        @rpc(_returns=Array(Region))
        def ListRegions(ctx):
            """The preset regions and their scenarios."""
            return [Region(id=r["id"], name=r["name"], scenarios=r["scenarios"]) for r in regions()]

        @rpc(Unicode(min_occurs=1, nillable=False), _returns=Unicode)
        def CreateLandscape(ctx, spec):
            """Register a landscape spec (JSON text, as POST /api/v1/landscapes); its id."""
            try:
                try:
                    data = json.loads(spec)
                except json.JSONDecodeError as e:
                    raise InputError(("spec", f"not valid JSON: {e}")) from None
                if not isinstance(data, dict):
                    raise InputError(("spec", "must be a JSON object"))
                return store.create(data)
            except Exception as e:
                raise _fault(e) from None

    return SiatLandscapes


def make_soap_app(store, settings):
    app = Application([make_service(store, settings)], tns=TNS, name="SiatLandscapes",
                      in_protocol=Soap11(validator="lxml"), out_protocol=Soap11())
    return SoapGuard(WsgiApplication(app), app, settings)


def fault_envelope(code: str, message: str) -> bytes:
    return (f"<?xml version='1.0' encoding='UTF-8'?>\n<soap11env:Envelope xmlns:soap11env=\"{ENV}\">"
            f"<soap11env:Body><soap11env:Fault><faultcode>soap11env:{code}</faultcode>"
            f"<faultstring>{escape(message)}</faultstring></soap11env:Fault></soap11env:Body>"
            f"</soap11env:Envelope>").encode()


class SoapGuard:
    """WSGI middleware in front of spyne: size and DOCTYPE guard, per-address WSDL."""

    def __init__(self, wsgi, spyne_app, settings):
        self.wsgi, self.spyne_app, self.settings = wsgi, spyne_app, settings
        self._wsdl: dict[str, bytes] = {}
        self._lock = threading.Lock()

    def __call__(self, environ, start_response):
        if environ.get("REQUEST_METHOD") == "GET" and environ.get("QUERY_STRING", "").lower().startswith("wsdl"):
            body = self.wsdl(self.address(environ))
            start_response("200 OK", [("Content-Type", "text/xml; charset=utf-8"), ("Content-Length", str(len(body)))])
            return [body]
        if environ.get("REQUEST_METHOD") == "POST":
            limit = self.settings.soap_max_body_bytes
            try:
                declared = int(environ.get("CONTENT_LENGTH") or 0)
            except ValueError:
                declared = 0
            if declared > limit:
                return self.refuse(start_response, f"request body: {declared} bytes is over the limit of {limit}")
            body = environ["wsgi.input"].read(limit + 1)
            if len(body) > limit:
                return self.refuse(start_response, f"request body: over the limit of {limit} bytes")
            if b"<!doctype" in body.lower():
                return self.refuse(start_response, "request body: XML with a DOCTYPE is not accepted "
                                                   "(no DTDs, no entities)")
            environ["wsgi.input"] = io.BytesIO(body)
            environ["CONTENT_LENGTH"] = str(len(body))
        return self.client_faults_as_400(environ, start_response)

    def client_faults_as_400(self, environ, start_response):
        """spyne answers every fault with 500; a Client fault (the request's fault) gets 400
        here, so that no input gives a 500. Server faults keep 500."""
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
        status = "400 Bad Request" if b"<faultcode>soap11env:Client" in body else held["status"]
        start_response(status, held["headers"])
        return [body]

    @staticmethod
    def refuse(start_response, message: str):
        body = fault_envelope("Client", message)
        start_response("400 Bad Request", [("Content-Type", "text/xml; charset=utf-8"),
                                           ("Content-Length", str(len(body)))])
        return [body]

    def address(self, environ) -> str:
        if self.settings.public_url:
            return self.settings.public_url.rstrip("/") + "/soap"
        scheme = environ.get("HTTP_X_FORWARDED_PROTO", environ.get("wsgi.url_scheme", "http")).split(",")[0].strip()
        host = environ.get("HTTP_X_FORWARDED_HOST", environ.get("HTTP_HOST", "localhost")).split(",")[0].strip()
        prefix = environ.get("HTTP_X_FORWARDED_PREFIX", "").rstrip("/")
        return f"{scheme}://{host}{prefix}{environ.get('SCRIPT_NAME', '/soap') or '/soap'}"

    def wsdl(self, url: str) -> bytes:
        with self._lock:
            if url not in self._wsdl:
                if len(self._wsdl) > 64:  # addresses are few; never let them pile up
                    self._wsdl.clear()
                doc = Wsdl11(self.spyne_app.interface)
                doc.build_interface_document(url)
                self._wsdl[url] = doc.get_interface_document()
            return self._wsdl[url]
