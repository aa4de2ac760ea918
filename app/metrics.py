"""Prometheus metrics of this worker: requests by route and status, render and generation
time, and the cache's hits and misses (read from its counters at scrape time)."""
from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram
from prometheus_client.core import CounterMetricFamily

BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30)


class Metrics:
    def __init__(self):
        self.registry = CollectorRegistry()
        self.requests = Counter("siat_requests_total", "HTTP requests", ["route", "method", "status"],
                                registry=self.registry)
        self.latency = Histogram("siat_request_seconds", "HTTP request time", ["route"], buckets=BUCKETS,
                                 registry=self.registry)
        self.render = Histogram("siat_render_seconds", "Time to render a view (cache misses)",
                                buckets=BUCKETS,
                                registry=self.registry)
        self.generate = Histogram("siat_generate_seconds", "Time to generate a landscape", buckets=BUCKETS,
                                  registry=self.registry)
        self._cache = None
        self._series: dict[tuple, tuple] = {}   # (route, method, status) -> its two series
        self.registry.register(self)

    def observe_request(self, route: str, method: str, status: int, seconds: float) -> None:
        """One request: its count and its time. The labelled series are looked up once each
        (prometheus_client's labels() costs as much as the rest of a cache hit's bookkeeping)."""
        key = (route, method, status)
        series = self._series.get(key)
        if series is None:
            series = (self.requests.labels(route, method, str(status)), self.latency.labels(route))
            if len(self._series) < 4096:   # methods are the client's to choose: bounded
                self._series[key] = series
        series[0].inc()
        series[1].observe(seconds)

    def watch(self, cache) -> None:
        self._cache = cache

    def collect(self):
        """Cache counters as Prometheus counters, straight from the cache's own."""
        if self._cache is None:
            return
        stats = self._cache.stats()
        hits = CounterMetricFamily("siat_cache_hits", "Cache hits by layer", labels=["layer"])
        for layer, n in stats["hits"].items():
            hits.add_metric([layer], n)
        yield hits
        yield CounterMetricFamily("siat_cache_misses", "Cache misses (rendered or made)",
                                  value=stats["misses"])
        yield CounterMetricFamily("siat_cache_coalesced", "Requests that waited for an identical one",
                                  value=stats["coalesced"])
        yield CounterMetricFamily("siat_cache_errors", "Cache store faults", value=stats["errors"])
