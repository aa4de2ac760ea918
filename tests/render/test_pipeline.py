"""The path of a view: the scene is built once, off the render thread, which only uploads and
draws; the bytes are those of a view rendered alone, and of the same view in another process."""
import hashlib
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

from render_landscapes import make_landscape

from engine.landscape import generate
from engine.render import ViewParams, render_view
from engine.render import scene as scene_module
from engine.render.scene import SceneCache
from engine.spec import preset_spec

ROOT = Path(__file__).resolve().parents[2]


def test_concurrent_views_of_a_new_scene_build_it_once():
    landscape, cache = make_landscape(seed=101), SceneCache()
    go, got = threading.Barrier(6), []

    def ask():
        go.wait()
        got.append(cache.get(landscape, "POLICY"))

    threads = [threading.Thread(target=ask) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 6 and len({id(s) for s in got}) == 1, "one Scene, built once, for all six"
    assert cache.get(landscape, "POLICY") is got[0], "and kept"
    assert cache.get(landscape, "baseline") is not got[0]


def test_the_render_thread_neither_builds_scenes_nor_casts_shadows(monkeypatch):
    where = []

    def recorded(fn):
        def call(*args, **kwargs):
            where.append((fn.__name__, threading.current_thread().name))
            return fn(*args, **kwargs)
        return call

    monkeypatch.setattr(scene_module, "build_scene", recorded(scene_module.build_scene))
    monkeypatch.setattr(scene_module, "sun_shadows", recorded(scene_module.sun_shadows))
    landscape = make_landscape(seed=102)
    params = ViewParams(width=160, height=120, datetime="2025-03-02T09:00:00")
    worker = threading.Thread(target=render_view, args=(landscape, "baseline", params), name="a-worker")
    worker.start()
    worker.join()
    assert sorted(where) == [("build_scene", "a-worker"), ("sun_shadows", "a-worker")]


def test_views_rendered_side_by_side_are_the_bytes_of_views_rendered_alone():
    landscapes = [make_landscape(seed=s) for s in (103, 104, 105)]
    views = [(ls, sc, ViewParams(style=st, width=200, height=150, legend=True))
             for ls in landscapes for sc in ("baseline", "POLICY") for st in ("realistic", "schematic")]
    together = [None] * len(views)

    def one(i):
        together[i] = render_view(*views[i])

    threads = [threading.Thread(target=one, args=(i,)) for i in range(len(views))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert together == [render_view(*v) for v in views]


#: Renders views and prints their SHA-256s: run in fresh processes by the test below.
DIGESTS = """
import hashlib, json, sys
from engine.landscape import generate
from engine.render import ViewParams, render_view
from engine.spec import preset_spec
landscape = generate(preset_spec("DE14", n=7))
views = [ViewParams(**v) for v in json.loads(sys.argv[1])]
print(json.dumps([hashlib.sha256(render_view(landscape, "CAP209", v)).hexdigest() for v in views]))
"""


def test_the_same_view_is_the_same_bytes_in_any_process():
    """Fresh processes (their own EGL context, shaders, scenes and numba kernels) render the
    bytes this one does, in both styles, with and without anti-aliasing, JPEG and PNG."""
    views = [dict(style=style, antialias=aa, format=fmt, width=240, height=180, yaw=yaw,
                  datetime="2025-09-01T17:30:00", highlight=True)
             for style in ("realistic", "schematic") for aa in (True, False)
             for fmt, yaw in (("jpeg", 40), ("png", 250))]
    arg = json.dumps(views)
    procs = [subprocess.Popen([sys.executable, "-c", DIGESTS, arg], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    landscape = generate(preset_spec("DE14", n=7))
    here = [hashlib.sha256(render_view(landscape, "CAP209", ViewParams(**v))).hexdigest() for v in views]
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert json.loads(out) == here
    assert len(set(here)) == len(here), "eight different views"


def test_a_request_goes_before_the_background_jobs_that_wait():
    """The warm-up's jobs (in_background) never hold a request's view up beyond the one that
    is running: a job submitted later but not in the background runs before them."""
    from engine.render import context
    order, running, gate = [], threading.Event(), threading.Event()

    def first(ctx, state):
        running.set()
        gate.wait(10)
        order.append("running")

    def submit(job, background):
        def go():
            if background:
                with context.in_background():
                    context.run(job)
            else:
                context.run(job)
        t = threading.Thread(target=go)
        t.start()
        return t

    threads = [submit(first, True)]
    assert running.wait(30)
    threads.append(submit(lambda ctx, state: order.append("background"), True))
    time.sleep(0.2)   # queued
    threads.append(submit(lambda ctx, state: order.append("request"), False))
    time.sleep(0.2)
    gate.set()
    for t in threads:
        t.join(30)
    assert order == ["running", "request", "background"]
