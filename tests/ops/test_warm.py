"""`siat warm` as an operator runs it: real processes, the real cache, then a server on it."""
import os
import re
import subprocess

import httpx
import pytest
from ops_testing import ROOT, SIAT, App, cached_views, decodes

# MT00's three scenarios x two styles x two viewpoints x one size: 12 small views.
SMALL = ["--regions", "MT00", "--yaws", "0,180", "--sizes", "160x120"]


def warm(cache_dir, *args, **env):
    env = {**os.environ, "SIAT_CACHE_DIR": str(cache_dir),
           **{f"SIAT_{k.upper()}": str(v) for k, v in env.items()}}
    return subprocess.run([*SIAT, "warm", *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)


def summary(r) -> tuple[int, int, int]:
    m = re.search(r"warm: (\d+) views \((\d+) rendered, (\d+) already cached\)", r.stdout)
    assert m, (r.stdout, r.stderr)
    return tuple(int(g) for g in m.groups())


def test_warm_renders_once_then_a_server_serves_hits(tmp_path):
    cache = tmp_path / "cache"
    first = warm(cache, *SMALL)
    assert first.returncode == 0, first.stderr
    assert summary(first) == (12, 12, 0)
    assert "warming" in first.stderr  # the progress bar, on stderr
    again = warm(cache, *SMALL)  # idempotent: all of it is found, nothing is rendered
    assert again.returncode == 0 and summary(again) == (12, 0, 12)
    views = cached_views(cache)
    assert len(views) == 12 and all(decodes(v, (160, 120)) for v in views.values())

    server = App(tmp_path, cache_dir=cache).start()
    try:
        with httpx.Client(base_url=server.url, timeout=60) as c:
            for scenario in ("baseline", "CAP209", "CAP219"):
                for style in ("realistic", "schematic"):
                    for yaw in (0, 180):
                        r = c.get(f"/api/v1/landscapes/MT00/views/{scenario}.jpg",
                                  params={"style": style, "yaw": yaw, "width": 160, "height": 120})
                        assert r.status_code == 200 and r.headers["x-cache"] == "HIT", (scenario, style, yaw)
            other = c.get("/api/v1/landscapes/MT00/views/baseline.jpg", params={"yaw": 90, "width": 160,
                                                                               "height": 120})
            assert other.headers["x-cache"] == "MISS"  # not warmed: the test can tell the difference
    finally:
        assert server.stop() == 0


def test_warm_across_processes_shares_one_cache(tmp_path, redis):
    cache = tmp_path / "cache"
    r = warm(cache, "--regions", "MT00,RO024", "--scenarios", "baseline,CAP209", "--styles", "schematic",
             "--yaws", "0,120,240", "--sizes", "128x96", "--processes", "3", redis_url=redis.url)
    assert r.returncode == 0, r.stderr
    assert summary(r) == (12, 12, 0) and "3 processes" in r.stdout
    views = cached_views(cache, redis.url)
    assert (sum(k.startswith("disk:") for k in views) == 12
            and sum(k.startswith("redis:") for k in views) == 12)
    assert all(decodes(v, (128, 96)) for v in views.values())
    # a second replica with an empty disk finds them all in Redis
    again = warm(tmp_path / "other", "--regions", "MT00,RO024", "--scenarios", "baseline,CAP209",
                 "--styles", "schematic", "--yaws", "0,120,240", "--sizes", "128x96", "--processes", "2",
                 redis_url=redis.url)
    assert again.returncode == 0 and summary(again) == (12, 0, 12)


@pytest.mark.parametrize("args, env, words", [
    (["--regions", "XX1"], {}, "--regions: no preset XX1; presets are RO024, MT00, DE14, SE061"),
    (["--scenarios", "CAP999"], {}, "--scenarios: no scenario CAP999"),
    (["--sizes", "1024"], {}, "--sizes: '1024' is not WIDTHxHEIGHT"),
    (["--sizes", "8x8"], {}, "--sizes (width): Input should be greater than or equal to 16"),
    (["--sizes", "2048x1536"], {"max_size": 1024}, "the service serves at most 1024 px (SIAT_MAX_SIZE)"),
    (["--styles", "oil"], {}, "--styles (style): Input should be 'realistic' or 'schematic'"),
    (["--yaws", "north"], {}, "--yaws: not a comma-separated list of degrees"),
    (["--processes", "0"], {}, "--processes"),
    ([], {"cache_disk_mb": "-1"}, "SIAT_CACHE_DISK_MB: Input should be greater than or equal to 0"),
    ([], {"cache_disk_mb": "0"}, "no disk or Redis layer"),
])
def test_bad_input_is_a_clear_error(tmp_path, args, env, words):
    r = warm(tmp_path / "cache", *args, **env)
    assert r.returncode == 2
    assert words in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "cache" / "views").exists() or not cached_views(tmp_path / "cache")
