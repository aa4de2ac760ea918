#!/bin/sh
# The image's entrypoint. Commands:
#   serve [options]   the web service (the default): siat serve, SIAT_WORKERS processes
#   warm [options]    pre-render the standard views into the cache, then exit (a one-off job)
#   healthcheck       exit 0 if the service on 127.0.0.1:$SIAT_PORT answers /healthz
#   generate [opts]   siat generate (landscape grids into a mounted folder)
#   anything else     run as a program (sh, python, ...)
# SIAT_CACHE_DIR must be writable: a read-only or foreign-owned volume is a one-line error here,
# not a traceback from the server. `exec`, so the signals docker sends reach siat itself.
set -eu

SIAT="python -m app.cli"

check_cache_dir() {
    dir="${SIAT_CACHE_DIR:-.cache/siat}"
    if ! mkdir -p "$dir" 2>/dev/null || [ ! -w "$dir" ]; then
        echo "siat-entrypoint: SIAT_CACHE_DIR=$dir is not writable by uid $(id -u):" \
             "mount a volume it may write, or set SIAT_CACHE_DIR" >&2
        exit 73  # EX_CANTCREAT
    fi
}

cmd="${1:-serve}"
[ "$#" -gt 0 ] && shift
case "$cmd" in
    serve|warm)
        check_cache_dir
        exec $SIAT "$cmd" "$@" ;;
    generate)
        exec $SIAT "$cmd" "$@" ;;
    healthcheck)
        exec python - "${SIAT_PORT:-8000}" <<'PY'
import sys, urllib.request
url = f"http://127.0.0.1:{sys.argv[1]}/healthz"
try:
    with urllib.request.urlopen(url, timeout=4) as r:
        sys.exit(0 if r.status == 200 else 1)
except Exception as e:
    print(f"siat-entrypoint: {url}: {e}", file=sys.stderr)
    sys.exit(1)
PY
        ;;
    -*)
        check_cache_dir
        exec $SIAT serve "$cmd" "$@" ;;
    *)
        exec "$cmd" "$@" ;;
esac
