"""The path of a view: the scene is built once, off the render thread, which only uploads and
draws; the bytes are those of a view rendered alone."""
import threading

from render_landscapes import make_landscape

from engine.render import ViewParams, render_view
from engine.render import scene as scene_module
from engine.render.scene import SceneCache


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
