"""JSON log lines (one object per line) for containers; plain text for people at a terminal.

The request line (one per request, app.middleware.RequestContext) is the hot one: a cache hit
costs ~0.3 ms in all, and the logging module's record, caller lookup, handler and formatter
took a fifth of that again. ``request`` writes the same JSON line straight to the handler's
stream when :func:`configure` set JSON lines up and nothing else listens (the timestamp's
formatting kept per second); anything else (plain text, another handler, pytest's caplog)
gets an ordinary log record.
"""
from __future__ import annotations

import json
import logging
import sys
import time

log = logging.getLogger("siat")
#: json.dumps(..., ensure_ascii=False) makes a new encoder per call; one is enough
_encode = json.JSONEncoder(ensure_ascii=False).encode


def _timestamp(created: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(created)) + f".{int((created % 1) * 1000):03d}Z"


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out = {"ts": _timestamp(record.created),
               "level": record.levelname.lower(), "logger": record.name, "msg": record.getMessage()}
        out.update(getattr(record, "fields", {}))
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return _encode(out)


#: The JSON handler configure() installed, while it is the only one (see request()).
_json_handler: logging.StreamHandler | None = None
_second: list = [-1, ""]   # the second the formatted timestamp below is of, and that text


def configure(json_lines: bool, level: str) -> None:
    global _json_handler
    handler = logging.StreamHandler(sys.stderr)
    plain = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handler.setFormatter(JsonFormatter() if json_lines else plain)
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    _json_handler = handler if json_lines else None
    # our own request lines replace uvicorn's; spyne logs every Client fault (bad input, already
    # in the request line's status) at ERROR with a traceback
    for name in ("uvicorn.access", "spyne.application.client"):
        logging.getLogger(name).disabled = True


def request(fields: dict) -> None:
    """The request line: ``{"ts", "level": "info", "logger": "siat", "msg": "request", **fields}``,
    as JsonFormatter writes it, without a log record where only configure()'s handler listens."""
    handler = _json_handler
    if (handler is None or logging.root.handlers != [handler] or log.handlers
            or not log.isEnabledFor(logging.INFO)):
        log.info("request", extra={"fields": fields})
        return
    now = time.time()
    second = int(now)
    if second != _second[0]:
        _second[:] = [second, time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(second))]
    line = _encode({"ts": f"{_second[1]}.{int((now - second) * 1000):03d}Z", "level": "info",
                    "logger": "siat", "msg": "request", **fields})
    with handler.lock:
        try:
            handler.stream.write(line + "\n")
            handler.stream.flush()
        except (OSError, ValueError):   # a closed or broken stderr: as logging would, go on
            pass
