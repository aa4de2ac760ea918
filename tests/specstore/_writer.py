"""A writer process of the spec-store tests: python _writer.py URL PREFIX COUNT [GO_FILE].
Prints each id after its put returned (the store says it is durable), flushing each line."""
import sys
import time
from pathlib import Path

from specstore_testing import spec_bytes

from engine.specstore import open_spec_store

url, prefix, count, go = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
store = open_spec_store(url)
print("ready", flush=True)
if go:
    while not Path(go).exists():
        time.sleep(0.005)
for i in range(count):
    ident = f"{prefix}-{i}"
    store.put(ident, spec_bytes(ident))
    print(ident, flush=True)
store.close()
