"""uvicorn's h11 protocol with deadlines for the request head and body, for `siat serve`.

uvicorn bounds the idle time between requests (timeout_keep_alive: SIAT_KEEP_ALIVE_S) but not
a request while it arrives: a client sending its head or body at a byte a second, or stopping
halfway, holds its connection for good, and enough of them starve a service exposed without
nginx (whose client_header_timeout and client_body_timeout do this job in front of it). Here the
head must be complete within header_timeout_s of the start of the connection or, on a kept-alive
connection, of its first byte (an idle connection is keep-alive's, closed without a word), and
the body within body_timeout_s of the end of its head (whole times, not times between bytes: a
trickle does not reset them). Past either: 408 Request Timeout, if no response has begun, and
the connection closed; an app that was reading the body sees http.disconnect. Once a request has
arrived, its answer is the app's business (renders have their own timeout).
"""
from __future__ import annotations

import json
import logging

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

log = logging.getLogger("siat")

#: What the client is sending in each h11 state of theirs that has a deadline.
_PHASES = {h11.IDLE: "head", h11.SEND_BODY: "body"}


class TimedH11Protocol(H11Protocol):
    """H11Protocol plus one timer per connection, for the phase the client is in."""

    def __init__(self, *args, header_timeout_s: float = 30.0, body_timeout_s: float = 30.0, **kwargs):
        super().__init__(*args, **kwargs)
        self._limits = {"head": header_timeout_s, "body": body_timeout_s}
        self._phase: str | None = None
        self._timer = None
        self._answered = False  # a response went out: an empty IDLE is keep-alive, not a slow head

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._follow()

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        self._follow()

    def on_response_complete(self) -> None:
        self._answered = True
        super().on_response_complete()
        self._follow()  # pipelined bytes already here: the next head's deadline starts now

    def connection_lost(self, exc) -> None:
        self._cancel()
        super().connection_lost(exc)

    def _follow(self) -> None:
        """(Re)arm the timer when the client has moved on to another phase."""
        phase = None if self.transport.is_closing() else _PHASES.get(self.conn.their_state)
        if phase == "head" and self._answered and not self.conn.trailing_data[0]:
            phase = None  # idle between requests: uvicorn's keep-alive timer closes it
        if phase == self._phase:
            return
        self._cancel()
        self._phase = phase
        if phase is not None:
            self._timer = self.loop.call_later(self._limits[phase], self._expired, phase)

    def _cancel(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _expired(self, phase: str) -> None:
        self._timer = None
        if self.transport.is_closing():
            return
        limit = self._limits[phase]
        cycle = self.cycle if phase == "body" else None
        where = f" ({cycle.scope['method']} {cycle.scope['path']})" if cycle is not None else ""
        client = "{}:{:d}".format(*self.client) if self.client else "a client"
        log.warning("request %s from %s not complete within %g s%s: 408, connection closed",
                    phase, client, limit, where)
        if cycle is not None:
            if cycle.response_started:  # the app answered already (a 413, say): just close
                self.transport.close()
                return
            cycle.disconnected = True  # the app's reads end, its answer goes nowhere
            cycle.message_event.set()
        self.transport.write(_timeout_response(phase, limit))
        self.transport.close()


def _timeout_response(phase: str, limit: float) -> bytes:
    """408 in the service's error body, written as is: the connection closes after it."""
    field = "head" if phase == "head" else "body"
    rule = f"request {field} not complete within {limit:g} s"
    body = json.dumps({"error": "RequestTimeout", "status": 408, "message": rule,
                       "problems": [{"field": field, "rule": rule}]}).encode()
    return (b"HTTP/1.1 408 Request Timeout\r\ncontent-type: application/json\r\n"
            b"content-length: %d\r\nconnection: close\r\n\r\n%s" % (len(body), body))
