"""Browser clients of the service that are not its own pages, in a real Chromium: a page on
another origin reading a grid with a Range header (a CORS preflight) and drawing a WMS map
into a canvas it may read back; /docs rendering Swagger UI from the service's own files with no
network beyond the service (the page has no CDN to reach)."""

from urllib.parse import urlsplit

from web_testing import watch


def other_origin(url: str) -> str:
    """The same server under another origin: localhost instead of 127.0.0.1 (another host)."""
    parts = urlsplit(url)
    return f"{parts.scheme}://localhost:{parts.port}"


def test_a_page_on_another_origin_reads_grids_and_maps(browser, web_server):
    page_origin = other_origin(web_server.url)
    w = watch(browser.context, page_origin)
    refused = []
    w.page.on("response", lambda r: refused.append(r.url) if r.status >= 400 else None)
    w.page.goto(f"{page_origin}/crossdomain.xml")  # any page of the other origin will do
    result = w.page.evaluate(
        """async (api) => {
        const grid = await fetch(api + '/api/v1/landscapes/MT00/grids/baseline.asc',
                                 {headers: {Range: 'bytes=0-9'}});  // not a simple header: preflighted
        const text = await grid.text();
        const img = new Image();
        img.crossOrigin = 'anonymous';
        img.src = api + '/wms?SERVICE=WMS&VERSION=1.3.0&REQUEST=GetMap&LAYERS=MT00.baseline&STYLES='
                + '&CRS=CRS:84&BBOX=14.3,35.8,14.6,36.1&WIDTH=64&HEIGHT=64&FORMAT=image/png';
        await img.decode();
        const canvas = document.createElement('canvas');
        canvas.width = canvas.height = 64;
        const ctx = canvas.getContext('2d');
        ctx.drawImage(img, 0, 0);
        const px = ctx.getImageData(0, 0, 64, 64).data;    // throws if the image tainted the canvas
        return {status: grid.status, text, range: grid.headers.get('content-range'),
                etag: grid.headers.get('etag'), painted: px.some(v => v !== 0 && v !== 255)};
    }""",
        web_server.url,
    )
    assert result["status"] == 206 and result["text"] == "ncols 257\n"[:10]
    assert result["range"].startswith("bytes 0-9/") and result["etag"]
    assert result["painted"]
    assert not w.page_errors and [urlsplit(u).path for u in refused] in ([], ["/favicon.ico"]), refused


def test_docs_render_from_the_services_own_files(browser, web_server):
    w = watch(browser.context, web_server.url)
    w.page.goto(f"{web_server.url}/docs")
    w.page.wait_for_selector(".swagger-ui .info .title", timeout=60_000)
    assert "SIAT landscapes" in w.page.locator(".swagger-ui .info .title").inner_text()
    assert w.page.locator(".opblock-summary-path").count() >= 10  # the operations are listed
    w.clean()  # no request left the service: nothing from a CDN
