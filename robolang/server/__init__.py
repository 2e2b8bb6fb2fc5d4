"""Compute server: wire protocol, server process and client (docs/protocol.md).

- :func:`serve` runs a server in this thread (blocking); :class:`ServerThread` runs one
  in a background thread; :func:`start_local_server` spawns one as a separate process on
  a free loopback port and returns ``(process, host, port)``.
- :class:`Client` connects, ``init(robot)``, ``compute(request) -> Trajectory``,
  ``ping()``, ``close()``.
- ``robolang serve``: :func:`add_serve_arguments` / :func:`run_serve` (``robolang.server.cli``).

The names are imported on first use, so that a client does not load the server's
asyncio machinery and the server does not load the client's.
"""

import importlib

_HOMES = {"add_serve_arguments": "cli", "main": "cli", "run_serve": "cli",
          "Client": "client", "parse_address": "client",
          "LocalServer": "process", "ServerProcess": "process", "start_local_server": "process",
          "Limits": "protocol", "Message": "protocol",
          "ComputeServer": "server", "ServerConfig": "server", "ServerThread": "server",
          "serve": "server"}

__all__ = sorted(_HOMES)


def __getattr__(name):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_HOMES))
