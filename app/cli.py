"""The `siat` command line: generate landscapes, render views, serve the web service, warm its cache.

View options map onto engine.render.ViewParams through app.params, as every face's do."""
from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import typer

from engine.errors import EngineError, InputError, SpecError

PRESETS_HELP = "a preset NUTS x region: RO024, MT00, DE14, SE061"
CONTROLLERS_HELP = ("a calibration's output (siat calibrate): its controllers and intervals merged into "
                    "the spec, per land use, over the spec's own")

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="SIAT landscape generator (3DLG), perspective views and web service.")


@app.callback()
def _root() -> None:
    """Subcommands: generate, render, serve, warm, calibrate."""


def load_spec(region: str | None, spec_file: Path | None, seed: int | None, n: int | None,
              controllers: Path | None = None):
    """The spec from a preset region or a JSON file, with --seed / --n applied and a
    calibration's --controllers file merged in."""
    from engine.spec import parse_spec, preset_spec
    if (region is None) == (spec_file is None):
        raise SpecError(("--region/--spec", "give exactly one of --region CODE or --spec FILE.json"))
    if region is not None:
        sp = preset_spec(region, seed=seed, n=n)
    else:
        data = _json_file(spec_file, "--spec")
        if not isinstance(data, dict):
            raise SpecError(("--spec", "the spec must be a JSON object"))
        if seed is not None:
            data["seed"] = seed
        if n is not None:
            data["n"] = n
        sp = parse_spec(data)
    if controllers is not None:
        from engine.calibrate import merge_overrides
        sp = merge_overrides(sp, _json_file(controllers, "--controllers"), "--controllers")
    return sp


def _json_file(path: Path, option: str):
    """A JSON file of at most a spec's size limit, or a SpecError naming the option."""
    from engine.spec import MAX_SPEC_BYTES, check_spec_bytes
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_SPEC_BYTES + 1)  # not more than the limit, whatever the file holds
        size = path.stat().st_size if len(raw) > MAX_SPEC_BYTES else 0  # a FIFO's is 0
        check_spec_bytes(max(len(raw), size), option)
        return json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise SpecError((option, f"{path}: no such file")) from None
    except OSError as e:
        raise SpecError((option, f"{path}: cannot read it ({e.strerror or e})")) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SpecError((option, f"{path}: not valid JSON ({e})")) from None


def _out_dir(out: Path, option: str = "--out") -> Path:
    """Make the output directory now, before any work: a bad one is a clear error up front."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError((option, f"{out} exists and is not a directory")) from None
    except OSError as e:
        raise InputError((option, f"{out}: cannot create it ({e.strerror or e})")) from None
    if not os.access(out, os.W_OK):
        raise InputError((option, f"{out}: not writable"))
    return out


def _external(dem: Path | None, landuse: Path | None):
    from engine.grids import read_grid
    from engine.landscape import ExternalGrids
    return ExternalGrids(dem=read_grid(dem) if dem else None,
                         baseline=read_grid(landuse) if landuse else None)


@app.command()
def generate(
    out: Path = typer.Option(..., "--out",
                             help="directory to write the grids, report.json and preview.png into"),
    region: str | None = typer.Option(None, "--region", help=PRESETS_HELP),
    spec: Path | None = typer.Option(None, "--spec", help="a landscape spec (JSON)"),
    seed: int | None = typer.Option(None, "--seed", help="random seed (overrides the spec's)"),
    n: int | None = typer.Option(None, "--n", help="grid of (2**n+1)^2 cells of 20 m, 5..11"),
    dem: Path | None = typer.Option(None, "--dem",
                                       help="an ESRI ASCII DEM to use instead of the generated one"),
    landuse: Path | None = typer.Option(None, "--landuse",
                                           help="an ESRI ASCII baseline land-use grid (codes 1..9)"),
    all_presets: bool = typer.Option(False, "--all-presets", help="batch: every preset region"),
    seeds: str | None = typer.Option(None, "--seeds", help="batch: comma-separated seeds, e.g. 1,2,3"),
    controllers: Path | None = typer.Option(None, "--controllers", help=CONTROLLERS_HELP),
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
        if not jobs:
            raise SpecError(("--seeds", "give at least one seed"))
        _out_dir(out)
        with typer.progressbar(jobs, label="generating", file=sys.stderr) as bar:
            for r, s in bar:
                sp = load_spec(r, None if r else spec, s, n, controllers)
                write_all(make(sp, _external(dem, landuse)), out / sp.region / f"seed-{sp.seed}")
        typer.echo(f"wrote {len(jobs)} landscapes under {out}")
        return
    sp = load_spec(region, spec, seed, n, controllers)
    external = _external(dem, landuse)
    _out_dir(out)
    ls = make(sp, external)
    write_all(ls, out)
    for w in ls.report["normalisations"] + ls.report["warnings"] + ls.report["relaxations"]:
        typer.echo(f"note: {w}", err=True)
    typer.echo(f"wrote {ls.spec.region} ({ls.key}) to {out}")


@app.command()
def render(
    out: Path = typer.Option(..., "--out", help="image file to write: .jpg/.jpeg or .png"),
    region: str | None = typer.Option(None, "--region", help=PRESETS_HELP),
    spec: Path | None = typer.Option(None, "--spec", help="a landscape spec (JSON)"),
    scenario: str = typer.Option("baseline", "--scenario", help="baseline or a policy case (CAP209, ...)"),
    style: str = typer.Option("realistic", "--style", help="realistic | schematic"),
    seed: int | None = typer.Option(None, "--seed"),
    n: int | None = typer.Option(None, "--n"),
    yaw: float | None = typer.Option(None, "--yaw", help="view direction, degrees clockwise from north"),
    pitch: float | None = typer.Option(None, "--pitch",
                                          help="degrees; positive: above the POI, looking down"),
    distance: float | None = typer.Option(None, "--distance", help="m from observer to POI"),
    aov: float | None = typer.Option(None, "--aov", help="full vertical angle of view, degrees"),
    roll: float | None = typer.Option(None, "--roll"),
    width: int | None = typer.Option(None, "--width"),
    height: int | None = typer.Option(None, "--height"),
    datetime: str | None = typer.Option(None, "--datetime", help="ISO 8601: the sun's position"),
    quality: int | None = typer.Option(None, "--quality", help="JPEG quality 1..100"),
    poi: str | None = typer.Option(None, "--poi", help="x,y[,z] landscape-local metres"),
    highlight: bool = typer.Option(False, "--highlight", help="changed cells in dark blue"),
    legend: bool = typer.Option(False, "--legend", help="a legend of the land uses in view"),
    background: str | None = typer.Option(None, "--background", help="sky colour, hex: #87ceeb"),
    antialias: bool = typer.Option(True, "--antialias/--no-antialias",
                                   help="smooth edges (default); raw pixels without"),
    controllers: Path | None = typer.Option(None, "--controllers", help=CONTROLLERS_HELP),
):
    """Render a perspective view of a landscape to a JPEG or PNG file."""
    from app.params import IMAGE_SUFFIXES, view_params
    from engine.grids import atomic_write
    from engine.landscape import generate as make
    from engine.render import render_view
    suffix = out.suffix.lower().lstrip(".")
    if suffix not in IMAGE_SUFFIXES:
        raise InputError(("--out", "must end in .jpg, .jpeg or .png"))
    if out.is_dir():
        raise InputError(("--out", f"{out} is a directory; give an image file name"))
    params = view_params({"style": style, "yaw": yaw, "pitch": pitch, "distance": distance, "aov": aov,
                          "roll": roll, "width": width, "height": height, "datetime": datetime,
                          "quality": quality, "poi": poi, "highlight": highlight, "legend": legend,
                          "background": background, "antialias": antialias, "format": IMAGE_SUFFIXES[suffix]})
    sp = load_spec(region, spec, seed, n, controllers)
    if scenario not in sp.scenarios:
        from engine.errors import NotFoundError
        raise NotFoundError(f"--scenario: {scenario!r} is not in the spec; it has {', '.join(sp.scenarios)}",
                            "--scenario")
    _out_dir(out.parent)
    data = render_view(make(sp), scenario, params)
    atomic_write(out, data)
    typer.echo(f"wrote {out} ({params.width} x {params.height}, {params.style}, {scenario})")


@app.command()
def serve(
    host: str | None = typer.Option(None, "--host",
                                       help="address to bind (default SIAT_HOST or 127.0.0.1)"),
    port: int | None = typer.Option(None, "--port", help="port (default SIAT_PORT or 8000)"),
    workers: int = typer.Option(1, "--workers", envvar="SIAT_WORKERS", min=1,
                                help="worker processes (default SIAT_WORKERS or 1)"),
):
    """Run the web service: REST (/api/v1), OGC WPVS (/wpvs), SOAP (/soap?wsdl), /metrics."""
    import functools

    import uvicorn

    from app.protocol import TimedH11Protocol
    from engine.specstore import open_spec_store
    if host is not None:
        os.environ["SIAT_HOST"] = host
    if port is not None:
        os.environ["SIAT_PORT"] = str(port)
    settings = _env_settings()
    open_spec_store(settings.spec_db_url).close()  # a SQLite file it cannot open: one line, now
    from app.logs import configure
    configure(settings.log_json, settings.log_level)
    url = f"http://{settings.host}:{settings.port}"
    typer.echo(f"siat: serving on {url}  (API {url}/docs, WSDL {url}/soap?wsdl)", err=True)
    # After a graceful shutdown uvicorn re-raises the SIGTERM it handled, and the process would
    # end as killed by it (143); a stop that let in-flight requests finish is status 0.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    if settings.warm and workers == 1:  # this process serves: compile shaders while it imports the app
        from app.service import warm_in_background
        warm_in_background()
    # request heads and bodies with deadlines (app/protocol.py): slow clients cannot hold connections
    http = functools.partial(TimedH11Protocol, header_timeout_s=settings.header_timeout_s,
                             body_timeout_s=settings.body_timeout_s)
    uvicorn.run("app.main:create_app", factory=True, host=settings.host, port=settings.port, http=http,
                workers=workers, log_config=None, access_log=False, timeout_graceful_shutdown=30,
                timeout_keep_alive=settings.keep_alive_s)


#: The two sizes the SIAT Flex client asks for: its main view (the WPVS default) and the
#: half-size view of its side-by-side comparison of scenarios.
WARM_SIZES = "1024x768,512x384"
#: The standard viewpoints: looking north, east, south and west at the landscape's centre,
#: at the default pitch and distance.
WARM_YAWS = "0,90,180,270"


@app.command()
def warm(
    regions: str | None = typer.Option(None, "--regions", help="comma-separated presets (default: all)"),
    scenarios: str | None = typer.Option(None, "--scenarios",
                                            help="comma-separated scenarios (default: each region's all)"),
    styles: str = typer.Option("realistic,schematic", "--styles", help="comma-separated render styles"),
    yaws: str = typer.Option(WARM_YAWS, "--yaws", help="viewpoints: degrees clockwise from north"),
    sizes: str = typer.Option(WARM_SIZES, "--sizes", help="comma-separated WIDTHxHEIGHT"),
    processes: int = typer.Option(1, "--processes", min=1, max=64,
                                  help="processes rendering a slice each (they share the cache)"),
):
    """Pre-render the views SIAT shows into the configured cache (SIAT_CACHE_DIR, SIAT_REDIS_URL):
    each preset x scenario x style x viewpoint x size, as JPEG. Views already cached are skipped."""
    import multiprocessing
    import queue
    import time
    settings = _env_settings()
    from app.logs import configure
    configure(settings.log_json, settings.log_level)
    jobs = _warm_jobs(regions, scenarios, styles, yaws, sizes, settings)
    if not settings.redis_url and not (settings.cache_disk_mb and settings.cache_dir):
        raise InputError(("SIAT_CACHE_DISK_MB", "the cache has no disk or Redis layer: warmed views "
                                                "would be gone when this command ends"))
    start, counts = time.perf_counter(), {"rendered": 0, "cached": 0}
    step = -(-len(jobs) // processes)  # contiguous slices: each landscape in few processes
    slices = [jobs[i:i + step] for i in range(0, len(jobs), step)]
    processes = len(slices)
    with typer.progressbar(length=len(jobs), label="warming", file=sys.stderr) as bar:
        def done(hit: bool) -> None:
            counts["cached" if hit else "rendered"] += 1
            bar.update(1)

        if processes == 1:
            _warm_slice(jobs, done)
        else:  # spawned, not forked: each child starts its own EGL context and render thread
            ctx = multiprocessing.get_context("spawn")
            results = ctx.Queue()
            children = [ctx.Process(target=_warm_child, args=(part, results), daemon=True) for part in slices]
            for child in children:
                child.start()
            running = len(children)
            try:
                while running:
                    try:
                        kind, value = results.get(timeout=1.0)
                    except queue.Empty:
                        if all(c.exitcode is not None for c in children) and results.empty():
                            raise EngineError("a warm-up process ended without finishing its views") from None
                        continue
                    if kind == "view":
                        done(value)
                    elif kind == "error":
                        raise EngineError(value)
                    else:
                        running -= 1
            finally:
                for child in children:
                    if child.is_alive():
                        child.terminate()
                    child.join()
    typer.echo(f"warm: {len(jobs)} views ({counts['rendered']} rendered, {counts['cached']} already cached) "
               f"in {time.perf_counter() - start:.1f} s, {processes} process{'es' if processes > 1 else ''}")


@app.command()
def calibrate(
    landcover: Path = typer.Option(..., "--landcover",
                                   help="a real land-cover grid: GeoTIFF or ESRI ASCII, "
                                        "projected (cells in m)"),
    out: Path = typer.Option(..., "--out",
                             help="JSON file to write: {\"controllers\": ..., \"intervals\": ...}"),
    classes: Path | None = typer.Option(None, "--classes",
                                        help="class table, JSON or CSV (code,land_use); default NLCD "
                                             "(engine/data/nlcd_classes.json)"),
    seed: int = typer.Option(0, "--seed", help="seeds the optimiser and the landscapes it generates"),
    n: int = typer.Option(8, "--n", help="landscapes of (2**n+1)^2 cells of 20 m; they must cover a window"),
    window_km: float = typer.Option(5.0, "--window-km", help="window side, km"),
    elevation: str | None = typer.Option(None, "--elevation",
                                         help="the landscapes' elevation shares, e.g. lowland=0.4,hills=0.6"),
    windows: int | None = typer.Option(None, "--windows", min=1,
                                       help="tuning windows, spread over the grid's first half (default 4)"),
    popsize: int | None = typer.Option(None, "--popsize", min=1,
                                       help="candidates per generation, times the parameters (default 2)"),
    maxiter: int | None = typer.Option(None, "--maxiter", min=0,
                                       help="generations of differential evolution after the first "
                                            "(default 15)"),
    min_patch_ha: float = typer.Option(0.05, "--min-patch-ha",
                                       help="smallest patch_ha tried, ha (default 0.05: two cells)"),
    report: Path | None = typer.Option(None, "--report",
                                       help="also write the fit as JSON: windows, errors before and after"),
):
    """Tune the controllers, intervals and patch sizes to a real land-cover grid: generated
    landscapes with each 5 km window's shares should have its class metrics (patch density,
    mean patch area, edge density, largest patch index, shape index). Prints the median
    relative error on held-out windows (the grid's second half), defaults and calibrated."""
    from engine import calibrate as cal
    from engine.grids import atomic_write
    heights = _elevation(elevation)
    grid, cellsize = cal.read_landcover(landcover, cal.load_classes(classes))
    _out_dir(out.parent)
    bar = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = typer.progressbar(length=total, label="calibrating", file=sys.stderr)
            bar.__enter__()
        bar.update(done - bar.pos)

    try:
        result = cal.calibrate(grid, cellsize, seed=seed, n=n, window_m=window_km * 1000.0,
                               elevation=heights, progress=progress,
                               popsize=popsize or cal.POPSIZE,
                               maxiter=cal.MAXITER if maxiter is None else maxiter,
                               tune_windows=windows or cal.TUNE_WINDOWS, min_patch_ha=min_patch_ha)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
    atomic_write(out, json.dumps(result.overrides, indent=2) + "\n")
    if report is not None:
        _out_dir(report.parent, "--report")
        atomic_write(report, json.dumps(cal.result_report(result), indent=2) + "\n")
    typer.echo(f"held-out windows: median relative error {result.default['median']:.3f} (defaults) -> "
               f"{result.calibrated['median']:.3f} (calibrated); {result.evaluations} candidates in "
               f"{result.seconds:.0f} s; wrote {out}")


def _elevation(text: str | None) -> dict | None:
    if text is None:
        return None
    from engine.spec import ELEVATION_CLASSES
    out = {}
    for part in _names(text, "--elevation"):
        key, eq, value = part.partition("=")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            eq = ""
        if not eq or key.strip() not in ELEVATION_CLASSES:
            raise InputError(("--elevation", f"{part!r}: give class=share, "
                                             f"classes {', '.join(ELEVATION_CLASSES)}"))
    return out


def _env_settings():
    """Settings from SIAT_*; a bad value is a clear error naming the variable, not a traceback."""
    from pydantic import ValidationError

    from app.settings import Settings
    try:
        return Settings()
    except ValidationError as e:
        raise InputError([("SIAT_" + "_".join(map(str, err["loc"])).upper(),
                           err["msg"].removeprefix("Value error, "))
                          for err in e.errors()]) from None


def _warm_jobs(regions, scenarios, styles, yaws, sizes, settings) -> list[tuple[str, str, dict]]:
    """(region, scenario, view params) of every view to warm, in region order; each checked."""
    from app.params import view_params
    from engine.spec import presets
    known = presets()
    codes = _names(regions, "--regions") if regions else list(known)
    unknown = [c for c in codes if c not in known]
    if unknown:
        raise InputError(("--regions", f"no preset {', '.join(unknown)}; presets are {', '.join(known)}"))
    wanted = _names(scenarios, "--scenarios") if scenarios else None
    have = {sc for c in codes for sc in known[c]["scenarios"]}
    if wanted and set(wanted) - have:
        raise InputError(("--scenarios", f"no scenario {', '.join(sorted(set(wanted) - have))} in "
                                         f"{', '.join(codes)}; they have {', '.join(sorted(have))}"))
    style_list = _names(styles, "--styles")
    try:
        yaw_list = [float(y) for y in _names(yaws, "--yaws")]
    except ValueError:
        raise InputError(("--yaws", f"not a comma-separated list of degrees: {yaws!r}")) from None
    size_list = []
    for text in _names(sizes, "--sizes"):
        w, x, h = text.lower().partition("x")
        if not (x and w.isdigit() and h.isdigit()):
            raise InputError(("--sizes", f"{text!r} is not WIDTHxHEIGHT, e.g. 1024x768"))
        if max(int(w), int(h)) > settings.max_size:
            raise InputError(("--sizes", f"{text}: the service serves at most {settings.max_size} px "
                                         "(SIAT_MAX_SIZE)"))
        size_list.append((int(w), int(h)))
    views = [{"style": st, "yaw": y, "width": w, "height": h}
             for st in style_list for y in yaw_list for w, h in size_list]
    options = {"style": "--styles", "yaw": "--yaws", "width": "--sizes", "height": "--sizes"}
    for v in views:  # a bad style or size is an InputError naming the option, before any work
        try:
            view_params(v)
        except InputError as e:
            raise InputError([(f"{options.get(f, f)} ({f})", r) for f, r in e.problems]) from None
    return [(c, sc, v) for c in codes for sc in known[c]["scenarios"] if wanted is None or sc in wanted
            for v in views]


def _names(text: str, option: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise InputError((option, "give at least one, comma-separated"))
    return names


def _warm_slice(jobs, done) -> None:
    """Render what is missing of `jobs` into the configured cache; done(hit) after each view.
    The cache's single flight (and Redis lock) keeps a view from being rendered twice at once."""
    from app.params import view_params
    from app.service import build_store
    from engine.render import render_view
    store = build_store(_env_settings(), specs=False)  # presets only
    try:
        for ident, scenario, given in jobs:
            params = view_params({**given, "format": "jpeg"})
            key = store.view_key(ident, scenario, params)
            _, hit = store.cache.get_or_create(  # no render timeout: a batch job waits
                key, lambda ident=ident, scenario=scenario, params=params:
                    render_view(store.landscape(ident), scenario, params))
            done(hit)
    finally:
        store.close()


def _warm_child(jobs, results) -> None:
    """One process of `siat warm --processes N`: its slice, each view reported to the parent."""
    try:
        from app.logs import configure
        settings = _env_settings()
        configure(settings.log_json, settings.log_level)
        _warm_slice(jobs, lambda hit: results.put(("view", hit)))
    except Exception as e:
        results.put(("error", str(e) if isinstance(e, EngineError) else f"{type(e).__name__}: {e}"))
    else:
        results.put(("end", None))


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
    except OSError as e:  # a file the command had to read or write (disk full, permissions...)
        where = f"{e.filename}: " if e.filename else ""
        typer.echo(f"error: {where}{e.strerror or e}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
