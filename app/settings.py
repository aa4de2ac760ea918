"""Every setting of the service, in one place; each from the environment as SIAT_<NAME>."""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

#: A list setting, from a comma-separated variable (SIAT_CORS_ORIGINS=https://a.org,https://b.org).
Names = Annotated[list[str], NoDecode]


class Settings(BaseSettings):
    # an empty variable (compose's ${SIAT_X:-}) means "not set": the default
    model_config = SettingsConfigDict(env_prefix="SIAT_", extra="ignore", env_ignore_empty=True)

    host: str = Field("127.0.0.1", description="address siat serve binds")
    port: int = Field(8000, ge=0, le=65535)
    public_url: str | None = Field(None, description="base URL clients see (behind a proxy); "
                                                      "else taken from the request and X-Forwarded-* headers")
    cache_dir: str = Field(".cache/siat", description="on-disk render cache (views, grids, reports)")
    cache_memory_mb: int = Field(256, ge=0, description="in-memory LRU of views and grids")
    cache_disk_mb: int = Field(2048, ge=0, description="on-disk store of views and grids")
    redis_url: str | None = Field(None, description="shared cache across replicas, e.g. redis://redis:6379/0")
    redis_ttl_s: float | None = Field(None, gt=0, description="expiry of Redis entries; none by default")
    spec_db_url: str = Field("sqlite:///.data/siat/specs.sqlite3",
                             description="durable store of the landscapes and indicator tables users POST, "
                                         "apart from the caches: sqlite:///relative/path, "
                                         "sqlite:////absolute/path or postgresql://user:password@host/db")
    landscapes_memory_mb: int = Field(256, ge=1, description="generated landscapes kept per process (MB of "
                                                             "their grids)")
    max_n: int = Field(10, ge=5, le=11, description="largest grid (2^n+1) the API generates")
    max_size: int = Field(4096, ge=16, le=4096, description="largest view width or height (px)")
    max_body_bytes: int = Field(1 << 20, ge=1024, description="largest request body (REST)")
    soap_max_body_bytes: int = Field(2 << 20, ge=1024, description="largest SOAP request body")
    soap_faults_http_200: bool = Field(False, description="send SOAP faults with HTTP 200: Flash Player in a "
                                                          "browser hands Flex no body of another status")
    render_timeout_s: float = Field(30.0, gt=0, description="a view, grid or report not made by then "
                                                            "(generating, rendering) gets 503 + Retry-After")
    header_timeout_s: float = Field(30.0, gt=0, description="a request head not complete this long after "
                                                            "the connection (or its first byte): 408, closed")
    keep_alive_s: float = Field(75.0, gt=0, description="an idle connection is closed after this long: "
                                                        "longer than a proxy's own idle limit (60 s for "
                                                        "ingress-nginx and AWS ALB), so it never reuses one "
                                                        "being closed")
    body_timeout_s: float = Field(30.0, gt=0, description="a request body not complete this long after its "
                                                          "head: 408, closed")
    warm: bool = Field(True, description="compile the kernels and start EGL before the first request")
    cors_origins: Names = Field(["*"], description="origins whose browser pages may read the service "
                                                  "(CORS); '*' any, 'none' none")
    cors_methods: Names = Field(["GET", "HEAD"], description="methods a page on another origin may use; add "
                                                             "POST (with listed origins) for SOAP or specs")
    crossdomain_domains: Names = Field(["*"], description="Flash Player's /crossdomain.xml: SWF "
                                       "domains that may call the service (SOAP included); 'none': no file")
    gzip: bool = Field(True, description="gzip text answers (grids, XML, JSON) for clients that accept "
                                         "it; off when a proxy in front compresses")
    log_json: bool = Field(True, description="JSON log lines (one per request)")
    log_level: Literal["debug", "info", "warning", "error", "critical"] = Field("info")

    @field_validator("cors_origins", "cors_methods", "crossdomain_domains", mode="before")
    @classmethod
    def _split(cls, v):
        """Comma-separated; 'none' is the empty list (an empty variable means the default)."""
        if isinstance(v, str):
            return [] if v.strip().lower() == "none" else [p.strip() for p in v.split(",") if p.strip()]
        return v

    @field_validator("spec_db_url")
    @classmethod
    def _spec_db_url(cls, v):
        from engine.specstore import parse_url
        parse_url(v)  # ValueError naming the URL and the rule; nothing is opened here
        return v

    @field_validator("log_level", mode="before")
    @classmethod
    def _lower(cls, v):
        return v.lower() if isinstance(v, str) else v
