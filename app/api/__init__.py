"""REST routes: thin handlers that parse, call engine.store, and answer."""
