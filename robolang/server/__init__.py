"""Compute server: wire protocol, server process and client (docs/protocol.md).

- :func:`serve` runs a server in this thread (blocking); :class:`ServerThread` runs one
  in a background thread; :func:`start_local_server` spawns one as a separate process on
  a free loopback port and returns ``(process, host, port)``.
- :class:`Client` connects, ``init(robot)``, ``compute(request) -> Trajectory``,
  ``ping()``, ``close()``.
- ``robolang serve``: :func:`add_serve_arguments` / :func:`run_serve` (``robolang.server.cli``).
"""

from .cli import add_serve_arguments, main, run_serve
from .client import Client, parse_address
from .process import LocalServer, ServerProcess, start_local_server
from .protocol import Limits, Message
from .server import ComputeServer, ServerConfig, ServerThread, serve

__all__ = ["serve", "ServerThread", "ServerConfig", "ComputeServer", "Client",
           "parse_address", "start_local_server", "ServerProcess", "LocalServer", "Limits", "Message",
           "add_serve_arguments", "run_serve", "main"]
