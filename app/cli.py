"""The `siat` command line: generate landscapes (and, later, render views and serve)."""
from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import Optional

import typer

from engine.errors import EngineError, SpecError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="SIAT landscape generator (3DLG), perspective views and web service.")


@app.callback()
def _root() -> None:
    """Subcommands: generate, render, serve, warm."""


def load_spec(region: str | None, spec_file: Path | None, seed: int | None, n: int | None):
    """The spec from a preset region or a JSON file, with --seed / --n applied."""
    from engine.spec import parse_spec, preset_spec
    if (region is None) == (spec_file is None):
        raise SpecError(("--region/--spec", "give exactly one of --region CODE or --spec FILE.json"))
    if region is not None:
        return preset_spec(region, seed=seed, n=n)
    try:
        data = json.loads(spec_file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SpecError(("--spec", f"{spec_file}: no such file")) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SpecError(("--spec", f"{spec_file}: not valid JSON ({e})")) from None
    if not isinstance(data, dict):
        raise SpecError(("--spec", "the spec must be a JSON object"))
    if seed is not None:
        data["seed"] = seed
    if n is not None:
        data["n"] = n
    return parse_spec(data)


def _external(dem: Path | None, landuse: Path | None):
    from engine.grids import read_grid
    from engine.landscape import ExternalGrids
    return ExternalGrids(dem=read_grid(dem) if dem else None, baseline=read_grid(landuse) if landuse else None)


@app.command()
def generate(
    out: Path = typer.Option(..., "--out", help="directory to write the grids, report.json and preview.png into"),
    region: Optional[str] = typer.Option(None, "--region", help="a preset NUTS x region: RO024, MT00, DE14, SE061"),
    spec: Optional[Path] = typer.Option(None, "--spec", help="a landscape spec (JSON)"),
    seed: Optional[int] = typer.Option(None, "--seed", help="random seed (overrides the spec's)"),
    n: Optional[int] = typer.Option(None, "--n", help="grid of (2**n+1)^2 cells of 20 m, 5..11"),
    dem: Optional[Path] = typer.Option(None, "--dem", help="an ESRI ASCII DEM to use instead of the generated one"),
    landuse: Optional[Path] = typer.Option(None, "--landuse", help="an ESRI ASCII baseline land-use grid (codes 1..9)"),
    all_presets: bool = typer.Option(False, "--all-presets", help="batch: every preset region"),
    seeds: Optional[str] = typer.Option(None, "--seeds", help="batch: comma-separated seeds, e.g. 1,2,3"),
):
    """Generate a landscape: dem.asc, baseline.asc, <policy>.asc, <policy>-changes.asc,
    sub-land-use grids (each with .prj), report.json and preview.png."""
    from engine.export import write_all
    from engine.landscape import generate as make
    from engine.spec import presets
    if all_presets or seeds:
        regions = list(presets()) if all_presets else [None]
        if not all_presets and region is None and spec is None:
            raise SpecError(("--seeds", "give --region, --spec or --all-presets with --seeds"))
        seed_list = _seed_list(seeds) if seeds else [seed]
        jobs = [(r or region, s) for r in regions for s in seed_list]
        with typer.progressbar(jobs, label="generating", file=sys.stderr) as bar:
            for r, s in bar:
                sp = load_spec(r, None if r else spec, s, n)
                write_all(make(sp, _external(dem, landuse)), out / sp.region / f"seed-{sp.seed}")
        typer.echo(f"wrote {len(jobs)} landscapes under {out}")
        return
    sp = load_spec(region, spec, seed, n)
    ls = make(sp, _external(dem, landuse))
    write_all(ls, out)
    for w in ls.report["warnings"] + ls.report["relaxations"]:
        typer.echo(f"note: {w}", err=True)
    typer.echo(f"wrote {ls.spec.region} ({ls.key}) to {out}")


@app.command()
def serve(
    host: Optional[str] = typer.Option(None, "--host", help="address to bind (default SIAT_HOST or 127.0.0.1)"),
    port: Optional[int] = typer.Option(None, "--port", help="port (default SIAT_PORT or 8000)"),
    workers: int = typer.Option(int(os.environ.get("SIAT_WORKERS", "1")), "--workers",
                                help="worker processes (default SIAT_WORKERS or 1)"),
):
    """Run the web service: REST (/api/v1), OGC WPVS (/wpvs), SOAP (/soap?wsdl), /metrics."""
    import uvicorn
    from app.settings import Settings
    if host is not None:
        os.environ["SIAT_HOST"] = host
    if port is not None:
        os.environ["SIAT_PORT"] = str(port)
    settings = Settings()
    from app.logs import configure
    configure(settings.log_json, settings.log_level)
    url = f"http://{settings.host}:{settings.port}"
    typer.echo(f"siat: serving on {url}  (API {url}/docs, WSDL {url}/soap?wsdl)", err=True)
    # After a graceful shutdown uvicorn re-raises the SIGTERM it handled, and the process would
    # end as killed by it (143); a stop that let in-flight requests finish is status 0.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    uvicorn.run("app.main:create_app", factory=True, host=settings.host, port=settings.port,
                workers=workers, log_config=None, access_log=False, timeout_graceful_shutdown=30)


def _seed_list(text: str) -> list[int]:
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise SpecError(("--seeds", f"not a comma-separated list of integers: {text!r}")) from None


def main() -> None:
    """Entry point: engine errors become a message on stderr and exit status 2 (usage
    errors are click's, also status 2)."""
    try:
        app()
    except EngineError as e:
        typer.echo(f"error: {e}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
