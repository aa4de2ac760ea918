"""The visual language and the browser dialogues (report sections 5 and 6), as one router for
app.main to include: colour schemes, classify and legends; indicators and scenes; map images;
the pages."""

from fastapi import APIRouter

from . import colours, indicators, maps, pages

router = APIRouter()
for _module in (colours, indicators, maps, pages):
    router.include_router(_module.router)
