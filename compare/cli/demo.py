"""``serve`` (the page to play with the comparison) and ``animate`` (the fold animation)."""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from . import args as a

ANIMATION_MAX_LEVEL = 6  # deeper tetrahedra are under a pixel at the animation's sizes
ANIMATION_MAX_SIDE = 1024


def host_name(text: str) -> str:
    """A host to listen on: a name or address, no spaces, no scheme, no port."""
    text = text.strip()
    if not text or len(text) > 253 or any(c in text for c in " /\\@\0") or text.count(":") == 1:
        raise argparse.ArgumentTypeError(f"--host must be a host name or address like 127.0.0.1 or ::1 "
                                         f"(no scheme or port), got {text!r}")
    return text


def animation_size(text: str) -> tuple:
    """WIDTHxHEIGHT for the animation: 16 to 1024 pixels a side."""
    width, height = a.size(text)
    if not (16 <= width <= ANIMATION_MAX_SIDE and 16 <= height <= ANIMATION_MAX_SIDE):
        raise argparse.ArgumentTypeError(f"--size must be from 16x16 to {ANIMATION_MAX_SIDE}x{ANIMATION_MAX_SIDE} "
                                         f"for an animation, got {text!r}")
    return width, height


def register(commands) -> dict:
    """Add ``serve`` and ``animate``; returns ``{command: handler}``."""
    serve = commands.add_parser("serve", help="serve the page to play with the comparison (127.0.0.1 by default)")
    serve.add_argument("--port", type=a.whole_number(0, "--port", 65535), default=8000,
                       help="port (default 8000; 0 picks a free one)")
    serve.add_argument("--host", type=host_name, default="127.0.0.1",
                       help="address to listen on (default 127.0.0.1: this machine only)")
    serve.add_argument("--verbose", action="store_true", help="log every request on stderr")

    animate = commands.add_parser("animate", help="write the fold animation (.gif, or .mp4 with imageio-ffmpeg)")
    animate.add_argument("--out", type=Path, required=True, help="file to write: fold.gif or fold.mp4")
    animate.add_argument("--n", type=a.whole_number(1, "--n", ANIMATION_MAX_LEVEL), default=3,
                         help=f"last level built, 1..{ANIMATION_MAX_LEVEL} (default 3)")
    animate.add_argument("--size", type=animation_size, default=(240, 240),
                         help="WIDTHxHEIGHT of the picture above the caption (default 240x240)")
    animate.add_argument("--fps", type=a.whole_number(1, "--fps", 50), default=12, help="frames a second (default 12)")
    animate.add_argument("--frames-per-step", type=a.whole_number(1, "--frames-per-step", 60), default=6,
                         help="frames for each scale or fold (default 6)")
    return {"serve": cmd_serve, "animate": cmd_animate}


def _stop(signum, frame):
    raise KeyboardInterrupt


def cmd_serve(args) -> int:
    """Serve the page until Ctrl-C or SIGTERM; exit code 0."""
    from compare.demo.server import is_loopback, make_server

    try:
        server = make_server(args.host, args.port, verbose=args.verbose)
    except OSError as error:
        raise a.UsageError(f"cannot listen on {args.host}:{args.port} ({error.strerror or error}): "
                           "pick another --port or --host") from None
    if not is_loopback(args.host):
        print(f"warning: listening on {args.host}, not 127.0.0.1: anyone who can reach this machine can "
              "use this renderer", file=sys.stderr, flush=True)
    if server.worker.init_error:
        print(f"warning: {server.worker.init_error}; only trace will render", file=sys.stderr, flush=True)
    print(f"serving the demo on {server.url} (Ctrl-C stops)", flush=True)
    signal.signal(signal.SIGTERM, _stop)  # a service manager's stop is as clean as Ctrl-C
    # Ctrl-C (SIGINT) stops it even when started from a script in the background: a non-interactive shell starts
    # background jobs with SIGINT ignored, and Python then keeps it ignored instead of raising KeyboardInterrupt.
    signal.signal(signal.SIGINT, _stop)
    try:
        server.serve_forever()  # returns, or raises KeyboardInterrupt from _stop, once a signal has stopped it
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    print("stopped", file=sys.stderr, flush=True)
    return 0


def cmd_animate(args) -> int:
    """Check ``--out`` before any work, then render and write the animation."""
    from compare.demo.animation import FORMATS, make_animation, mp4_unavailable

    out = args.out
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise a.UsageError(f"--out must end in {' or '.join(FORMATS)}, got {str(out)!r}")
    if suffix == ".mp4" and mp4_unavailable():
        raise a.UsageError(mp4_unavailable())
    a.check_writable(out.parent if str(out.parent) else Path("."), "the folder of --out")
    if out.is_dir():
        raise a.UsageError(f"--out {out} is a folder: name a file like fold.gif")
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = make_animation(out, n=args.n, size=args.size, fps=args.fps, frames_per_step=args.frames_per_step)
    width, height = summary["size"]
    print(f"wrote {out}: {summary['frames']} frames, {width}x{height}, {summary['bytes'] / 2**20:.2f} MB "
          f"({summary['seconds']:.1f} s)", file=sys.stderr)
    return 0
