"""The command line, ``python -m compare <command>``: argparse on top of the library, imported by nothing else.

Bad input gets one line on stderr and exit code 2; output files appear only
once all the work they hold is done.
"""
from __future__ import annotations

import sys

from ..inputs import crop
from . import args as a
from . import bench, check, demo, render

COMMAND_MODULES = (render, check, bench, demo)


def build_parser():
    """The parser and ``{command: handler}``."""
    parser = a.Parser(prog="python -m compare",
                      description="Render the Sierpinski tetrahedron three ways and compare.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=a.Parser)
    handlers = {}
    for module in COMMAND_MODULES:
        handlers.update(module.register(commands))
    return parser, handlers


def main(argv=None) -> int:
    """Run one command; returns its exit code (2 for bad input, 130 when interrupted)."""
    from renderers.gl import GLUnavailable
    from renderers.meshes import MeshTooLarge
    from renderers.peers import PeerUnavailable

    argv = a.join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser, handlers = build_parser()
    try:
        args = parser.parse_args(argv)
        return handlers[args.command](args)
    except (a.UsageError, ValueError, MeshTooLarge, GLUnavailable, PeerUnavailable) as error:
        print(f"error: {crop(error) or type(error).__name__}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted; nothing was written", file=sys.stderr)
        return 130
