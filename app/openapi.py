"""Export the service's OpenAPI document: `python -m app.openapi [PATH]` (default
openapi/openapi.json). A test fails when the committed file is out of date."""
from __future__ import annotations

import json
import sys
from pathlib import Path

DEFAULT = Path(__file__).resolve().parents[1] / "openapi" / "openapi.json"


def document() -> dict:
    from app.main import create_app
    from app.settings import Settings
    return create_app(Settings(warm=False)).openapi()


def text() -> str:
    return json.dumps(document(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text(), encoding="utf-8")
    print(f"wrote {out}")
