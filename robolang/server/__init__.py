"""Compute server: wire protocol, server process and client (docs/protocol.md).

- :func:`serve` runs a server in this thread (blocking); :class:`ServerThread` runs one
  in a background thread; :func:`start_local_server` spawns one as a separate process on
  a free loopback port and returns ``(process, host, port)``.
- :class:`Client` connects, ``init(robot)``, ``compute(request) -> Trajectory``,
  ``ping()``, ``close()``.
- ``robolang serve``: :func:`add_serve_arguments` / :func:`run_serve` (``robolang.server.cli``).
"""

import importlib

#: Where each public name lives; a name's module is imported when it is first used, so
#: that ``robolang.server.process`` (spawning a server) costs no numpy or asyncio import
#: (docs/performance.md, start-up).
_EXPORTS = {
    "add_serve_arguments": "cli", "main": "cli", "run_serve": "cli",
    "Client": "client", "parse_address": "client",
    "LocalServer": "process", "ServerProcess": "process", "start_local_server": "process",
    "Limits": "protocol", "Message": "protocol",
    "ComputeServer": "server", "ServerConfig": "server", "ServerThread": "server",
    "serve": "server",
}


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["serve", "ServerThread", "ServerConfig", "ComputeServer", "Client",
           "parse_address", "start_local_server", "ServerProcess", "LocalServer", "Limits", "Message",
           "add_serve_arguments", "run_serve", "main"]
