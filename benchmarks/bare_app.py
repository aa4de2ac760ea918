"""The peer of benchmarks/service.py: a bare FastAPI endpoint that returns the same bytes from
memory, served by the same uvicorn. `python -m benchmarks.bare_app FILE PORT`."""
import sys

import uvicorn
from fastapi import FastAPI, Response

data = open(sys.argv[1], "rb").read()
app = FastAPI()


@app.get("/bytes")
async def bytes_() -> Response:
    return Response(content=data, media_type="image/jpeg")


if __name__ == "__main__":
    uvicorn.run(app, host="127.0.0.1", port=int(sys.argv[2]), log_level="warning", access_log=False)
