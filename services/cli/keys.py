"""``kagami keys``: a CurveZMQ key pair for every service and every client of the graph.

Stored as zmq.auth stores them: ``<keys>/public_keys/<name>.key`` (the set of who may connect:
delete a client's file to shut it out) and ``<keys>/private_keys/<name>.key_secret`` (give each
host only the secrets of what runs there).  Existing pairs are kept unless named with ``--force``.
CurveZMQ itself is switched on by ``security: {curve: true}`` in config/pipeline.yaml or
``KAGAMI_CURVE=1``; see docs/deploy.md.
"""
from __future__ import annotations

import argparse

from kagami.runtime.config import Graph
from kagami.runtime.errors import KagamiError
from kagami.runtime.security import PRIVATE_DIR, PUBLIC_DIR, make_keys


def cmd_keys(args) -> int:
    graph = Graph.load(args.pipeline)
    keys_dir = graph.keys_dir()
    names = graph.key_names()
    unknown = sorted(set(args.force or []) - set(names))
    if unknown:
        raise KagamiError(f"kagami keys --force {' '.join(unknown)}: not a service or client of {graph.source}; "
                          f"names: {', '.join(names)}")
    written = make_keys(keys_dir, [n for n in names if n not in (args.force or [])])
    written += make_keys(keys_dir, list(args.force or []), force=True)
    for name in names:
        role = "service" if name in graph.services else "client"
        print(f"{name:<20} {role:<8} {'new' if name in written else 'kept'}")
    print(f"keys in {keys_dir}: {PUBLIC_DIR}/ (who may connect), "
          f"{PRIVATE_DIR}/ (secret: only to the host that runs it)")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("keys", help="make CurveZMQ key pairs for every service and client",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--force", nargs="+", metavar="NAME",
                   help="make new pairs for these names (the old ones stop working)")
    p.add_argument("--pipeline", help="pipeline.yaml (default: config/pipeline.yaml)")
    p.set_defaults(func=cmd_keys)
