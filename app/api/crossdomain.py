"""/crossdomain.xml: Flash Player's cross-domain policy (SIAT_CROSSDOMAIN_DOMAINS), which a Flex
client from another domain needs before it may call the service, /soap with its SOAPAction
header included. Flash reads it at the host's root only: behind a path prefix the proxy must
serve it there."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from fastapi import APIRouter, HTTPException, Request, Response

router = APIRouter(include_in_schema=False)

#: What a SWF may send besides its body: the SOAP action and the body's type.
HEADERS = "SOAPAction,Content-Type"


@router.get("/crossdomain.xml")
def crossdomain(request: Request) -> Response:
    domains = request.app.state.settings.crossdomain_domains
    if not domains:
        raise HTTPException(404, "no cross-domain policy on this service (SIAT_CROSSDOMAIN_DOMAINS=none)")
    lines = [
        '<?xml version="1.0"?>',
        '<!DOCTYPE cross-domain-policy SYSTEM "http://www.adobe.com/xml/dtds/cross-domain-policy.dtd">',
        "<cross-domain-policy>",
        '  <site-control permitted-cross-domain-policies="master-only"/>',
    ]
    lines += [f"  <allow-access-from domain={quoteattr(d)}/>" for d in domains]
    lines += [
        f"  <allow-http-request-headers-from domain={quoteattr(d)} headers={quoteattr(HEADERS)}/>"
        for d in domains
    ]
    lines.append("</cross-domain-policy>\n")
    return Response("\n".join(lines), media_type="text/x-cross-domain-policy")
