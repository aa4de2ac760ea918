"""/docs: Swagger UI from the swagger-ui-bundle-v2 wheel's own files (no CDN: it works offline),
and /openapi.json, both under the prefix a proxy says (X-Forwarded-Prefix, SIAT_PUBLIC_URL)."""

from __future__ import annotations

from html import escape

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from swagger_ui_bundle import swagger_ui_path

from .common import prefix_of

router = APIRouter(include_in_schema=False)

ASSETS = ("swagger-ui.css", "swagger-ui-bundle.js", "favicon-32x32.png")
_MEDIA = {"css": "text/css; charset=utf-8", "js": "text/javascript; charset=utf-8", "png": "image/png"}


@router.get("/openapi.json")
def openapi(request: Request) -> JSONResponse:
    doc = request.app.openapi()
    prefix = prefix_of(request)
    if prefix:  # "Try it out" sends its requests through the proxy's prefix
        doc = {**doc, "servers": [{"url": prefix}]}
    return JSONResponse(doc)


@router.get("/docs")
def docs(request: Request) -> HTMLResponse:
    p = escape(prefix_of(request), quote=True)
    return HTMLResponse(f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>SIAT landscapes - API</title>
<link rel="stylesheet" href="{p}/docs/assets/swagger-ui.css">
<link rel="icon" type="image/png" href="{p}/docs/assets/favicon-32x32.png"></head>
<body><div id="swagger-ui"></div>
<script src="{p}/docs/assets/swagger-ui-bundle.js"></script>
<script>SwaggerUIBundle({{url: "{p}/openapi.json", dom_id: "#swagger-ui", deepLinking: true,
  presets: [SwaggerUIBundle.presets.apis, SwaggerUIBundle.SwaggerUIStandalonePreset], layout: "BaseLayout"}});
</script>
</body></html>""")


@router.get("/docs/assets/{name}")
def asset(name: str) -> Response:
    if name not in ASSETS:
        raise HTTPException(404, f"no such asset; assets are {', '.join(ASSETS)}")
    return FileResponse(
        str(swagger_ui_path / name),
        media_type=_MEDIA[name.rpartition(".")[2]],
        headers={"Cache-Control": "public, max-age=86400"},
    )
