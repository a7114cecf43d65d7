"""What the Serve HTTP proxy puts in front of the app: a request whose replica died under it
gets a 503 that says so.

When a replica's process dies (killed, out of memory, a crash in native code) the requests
it was answering fail inside Ray Serve's proxy with an actor error; the proxy sends no
response for those (uvicorn then answers a bare ``500 Internal Server Error``). Ray Serve
starts a new replica by itself (the health check, :mod:`.deployment`), and requests that
arrive meanwhile wait for it. The middleware here answers the lost ones with
``503 {"detail": REPLICA_LOST}`` and ``Retry-After``.

Ray Serve's proxy loads it from ``RAY_SERVE_HTTP_PROXY_CALLBACK_IMPORT_PATH``
(``workflows.serve.proxy:middlewares``), read from the environment of the Ray nodes:
``garment serve`` sets it for the local Ray it starts; on a cluster set it on every node
(cluster/kuberay/rayservice.yaml does).

:data:`NODE_ENV` is every setting the Ray nodes need for this service, the callback among
them: ``RAY_SERVE_PROXY_USE_GRPC=1`` makes the proxy reach the replica through the gRPC
server every replica runs anyway, instead of a Ray actor call with a streamed object per
response; a request costs the proxy and the replica ~40 % less CPU that way (GET /healthz
on a busy 2-core machine, against the actor call in the same run). A replica lost mid-request still ends
the request with no response started, so the 503 above stays.
"""

import json

IMPORT_PATH = "workflows.serve.proxy:middlewares"
REPLICA_LOST = ("the service's replica stopped before it answered (its process died); Ray Serve is starting a "
                "new one by itself: retry in a few seconds")
RETRY_AFTER_S = 5
NODE_ENV = {"RAY_SERVE_HTTP_PROXY_CALLBACK_IMPORT_PATH": IMPORT_PATH, "RAY_SERVE_PROXY_USE_GRPC": "1"}
"""The environment of every Ray node that runs the service's proxy or replicas (read when
Ray's processes start: ``garment serve`` sets it for the local Ray it starts)."""


class ReplicaLost:
    """Pure ASGI middleware: an HTTP request that ends with no response started gets the 503."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope.get("type") != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def watch(message):
            nonlocal started
            if message.get("type") == "http.response.start":
                started = True
            await send(message)

        await self.app(scope, receive, watch)
        if not started:
            body = json.dumps({"detail": REPLICA_LOST}).encode()
            await send({"type": "http.response.start", "status": 503, "headers": [
                (b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                (b"retry-after", str(RETRY_AFTER_S).encode())]})
            await send({"type": "http.response.body", "body": body})


def middlewares() -> list:
    """The proxy callback: the list of Starlette middlewares Serve wraps its proxy in."""
    from starlette.middleware import Middleware

    return [Middleware(ReplicaLost)]
