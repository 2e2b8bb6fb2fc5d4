"""``robolang serve``: the command line of the compute server.

``robolang.cli`` wires :func:`add_serve_arguments` and :func:`run_serve` into its
``serve`` subcommand; ``python -m robolang.server`` runs :func:`main`.
"""

from __future__ import annotations

import argparse
import logging
import sys

from .protocol import MIB
from .server import ServerConfig, serve


def add_serve_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``robolang serve`` to ``parser`` (and ``func=run_serve``)."""
    d = ServerConfig()
    parser.add_argument("--host", default=d.host,
                        help="address to listen on (default %(default)s, loopback only; any "
                             "other address exposes the server to the network)")
    parser.add_argument("--port", type=int, default=d.port,
                        help="TCP port (default: a free port, printed on start)")
    parser.add_argument("--max-request-mib", type=float, default=d.max_request_bytes / MIB,
                        metavar="M", help="largest request payload in MiB (default %(default)g)")
    parser.add_argument("--max-message-mib", "--max-reply-mib", dest="max_reply_mib",
                        type=float, default=d.max_reply_bytes / MIB, metavar="M",
                        help="largest reply (trajectory) payload in MiB (default %(default)g)")
    parser.add_argument("--max-connections", type=int, default=d.max_connections, metavar="N",
                        help="clients served at once (default %(default)s)")
    parser.add_argument("--max-connections-per-peer", type=int,
                        default=d.max_connections_per_peer, metavar="N",
                        help="clients served at once from one address (default %(default)s)")
    parser.add_argument("--workers", type=int, default=d.workers, metavar="N",
                        help="computations (child processes) running at once "
                             "(default %(default)s)")
    parser.add_argument("--compute-timeout", type=float, default=d.compute_timeout, metavar="S",
                        help="longest computation in wall-clock seconds (default %(default)g)")
    parser.add_argument("--cpu-budget", type=float, default=d.cpu_budget, metavar="S",
                        help="CPU seconds one computation may use (default %(default)g)")
    parser.add_argument("--nice-after", type=float, default=d.nice_after, metavar="S",
                        help="CPU seconds after which a computation runs at the lowest "
                             "priority (default %(default)g)")
    parser.add_argument("--memory-budget-mib", type=float, default=d.memory_budget / MIB,
                        metavar="M", help="memory one computation may use, MiB "
                                          "(default %(default)g)")
    parser.add_argument("--plan-budget", type=float, default=d.plan_budget, metavar="S",
                        help="longest search of one planned motion (JPOS ... AVOID), wall "
                             "seconds; a request's own budget is cut to it "
                             "(default %(default)g)")
    parser.add_argument("--write-timeout", type=float, default=d.write_timeout, metavar="S",
                        help="drop a client that takes no part of its reply for this long "
                             "(default %(default)g s)")
    parser.add_argument("--first-frame-timeout", type=float, default=d.first_frame_timeout,
                        metavar="S", help="a new connection's first complete frame must arrive "
                                          "within this time (default %(default)g s)")
    parser.add_argument("--idle-timeout", type=float, default=d.idle_timeout, metavar="S",
                        help="close a connection idle this long (default %(default)g s)")
    parser.add_argument("--frame-timeout", type=float, default=d.frame_timeout, metavar="S",
                        help="time allowed to receive the rest of a started frame "
                             "(default %(default)g s)")
    parser.add_argument("--watch-stdin", action="store_true",
                        help="exit when standard input closes (used by embedded servers)")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="log connections (-v) and requests (-vv) to stderr")
    parser.set_defaults(func=run_serve)
    return parser


def config_from_args(args: argparse.Namespace) -> ServerConfig:
    """The :class:`ServerConfig` the parsed options describe (InputError if invalid)."""
    return ServerConfig(host=args.host, port=args.port,
                        max_request_bytes=int(args.max_request_mib * MIB),
                        max_reply_bytes=int(args.max_reply_mib * MIB),
                        max_connections=args.max_connections,
                        max_connections_per_peer=args.max_connections_per_peer,
                        workers=args.workers, compute_timeout=args.compute_timeout,
                        cpu_budget=args.cpu_budget, nice_after=args.nice_after,
                        memory_budget=int(args.memory_budget_mib * MIB),
                        write_timeout=args.write_timeout, plan_budget=args.plan_budget,
                        first_frame_timeout=args.first_frame_timeout,
                        idle_timeout=args.idle_timeout, frame_timeout=args.frame_timeout)


def run_serve(args: argparse.Namespace, zygote=None) -> int:
    """Run the server the options describe until interrupted; return the exit status.

    ``zygote``: a zygote launched already (:func:`robolang.server.launch.launch_zygote`)."""
    try:
        config = config_from_args(args)
    except ValueError as exc:
        print(f"robolang serve: {exc}", file=sys.stderr)
        return 2
    level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)]
    logging.basicConfig(level=level, stream=sys.stderr,
                        format="%(asctime)s robolang serve: %(levelname)s: %(message)s")
    try:
        serve(config.host, config.port, config=config, watch_stdin=args.watch_stdin,
              zygote=zygote)
    except OSError as exc:
        print(f"robolang serve: cannot listen on {config.host}:{config.port}: {exc}",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    return 0


def main(argv=None, zygote=None) -> int:
    """``python -m robolang.server [options]`` (``zygote``: as :func:`run_serve`)."""
    parser = argparse.ArgumentParser(prog="robolang serve",
                                     description="Run the robolang trajectory compute server.")
    add_serve_arguments(parser)
    return run_serve(parser.parse_args(argv), zygote)
