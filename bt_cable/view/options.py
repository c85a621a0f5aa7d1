"""`bt-run`'s viewing flags (--view, --video, --show, --draw) and what they attach to a run."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bt_cable.errors import ConfigurationError
from bt_cable.language.loader import parse_set_option
from bt_cable.recording.recorder import Recorder
from bt_cable.view.draw import draw_tree, write_drawing
from bt_cable.view.live import LiveView
from bt_cable.view.server import DEFAULT_HOST, DEFAULT_PORT, LiveSource, ViewServer, is_loopback
from bt_cable.view.video import PassiveViewer, VideoRecorder

DEFAULT_VIDEO_FPS = 25.0
DEFAULT_VIDEO_SIZE = (640, 480)

log = logging.getLogger(__name__)


def port_number(text: str) -> int:
    """argparse type: a TCP port 0-65535 (0: any free port)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a port number 0-65535, got {text!r} (the viewer serves 127.0.0.1; "
            "name another interface with --host / --view-host)") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 0-65535, got {text!r}")
    return value


def video_size(text: str) -> tuple[int, int]:
    """argparse type: WIDTHxHEIGHT in pixels, e.g. 640x480."""
    width, _, height = text.lower().partition("x")
    try:
        size = (int(width), int(height))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 640x480; got {text!r}") \
            from None
    if not (16 <= size[0] <= 4096 and 16 <= size[1] <= 4096) or size[0] % 2 or size[1] % 2:
        raise argparse.ArgumentTypeError(
            f"video size must be even, 16-4096 pixels a side; got {text!r}")
    return size


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected frames per second, got {text!r}") from None
    if not 1.0 <= value <= 120.0:
        raise argparse.ArgumentTypeError(f"frame rate must be 1-120 fps; got {text!r}")
    return value


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the viewing flags to `bt-run`'s parser."""
    group = parser.add_argument_group("watching a run")
    group.add_argument("--draw", action="store_true",
                       help="draw the tree (SVG, as the snapshots draw it) without running it; "
                            "to --out FILE.svg, else to stdout")
    group.add_argument("--view", type=port_number, nargs="?", const=DEFAULT_PORT, default=None,
                       metavar="PORT",
                       help=f"serve a live view of the run at http://{DEFAULT_HOST}:PORT/ "
                            f"(default port {DEFAULT_PORT}; 0 picks a free one)")
    group.add_argument("--view-host", default=None, metavar="ADDRESS",
                       help=f"interface the live view serves on (default {DEFAULT_HOST})")
    group.add_argument("--view-wait", action="store_true",
                       help="with --view: wait for a browser to open the page before ticking")
    group.add_argument("--video", action="store_true",
                       help="record MP4 videos of the overview and wrist cameras (sim) into "
                            "the run folder; bt-view plays them with the scrubber")
    group.add_argument("--video-fps", type=_fps, default=DEFAULT_VIDEO_FPS, metavar="FPS",
                       help=f"video frame rate in backend time (default {DEFAULT_VIDEO_FPS:g})")
    group.add_argument("--video-size", type=video_size, default=DEFAULT_VIDEO_SIZE,
                       metavar="WxH", help="video frame size (default 640x480)")
    group.add_argument("--show", action="store_true",
                       help="open MuJoCo's passive viewer on the running scene (needs a display)")


def check_view_options(args: argparse.Namespace) -> None:
    """Refuse viewing flags that cannot work, before anything runs.

    Raises:
        ConfigurationError: With the flag and what to do instead.
    """
    if args.draw:
        if len(args.trees) > 1 and args.out is not None:
            raise ConfigurationError("--draw --out FILE draws one tree; give one tree file")
        return
    if args.view is None and (args.view_host or args.view_wait):
        raise ConfigurationError("--view-host and --view-wait go with --view [PORT]")
    if args.view is not None and len(args.trees) > 1:
        raise ConfigurationError("--view follows one run; give one tree file")
    if args.video and args.backend != "sim":
        raise ConfigurationError("--video records the sim cameras; use --backend sim")
    if args.video:
        try:
            # here: optional extra [video]: checked only when --video is given
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ConfigurationError("--video needs imageio-ffmpeg (pip install "
                                     "'bt-cable[video]')") from None
    if args.show and args.backend != "sim":
        raise ConfigurationError("--show opens the MuJoCo viewer; use --backend sim")
    if args.show and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigurationError("--show needs a display (neither DISPLAY nor WAYLAND_DISPLAY "
                                 "is set); use --view or --video instead")


def draw_trees(trees: Sequence[str], settings: Sequence[str], out: Path | None) -> int:
    """`bt-run --draw`: write each tree's drawing; returns the exit status (0).

    Args:
        trees: Tree files.
        settings: `--set` values ("comb.length=4cm").
        out: The SVG file, or None for stdout.
    """
    overrides = dict(parse_set_option(text) for text in settings)
    for tree in trees:
        svg = draw_tree(Path(tree), overrides)
        write_drawing(svg, out)
        if out is not None:
            print(f"bt-run: drew {tree} -> {out}", file=sys.stderr)
    return 0


class ViewSession:
    """The recorders and server that `--view`, `--video` and `--show` attach to one run.

    Args:
        args: bt-run's parsed arguments.
        folder: The run folder.
        title: The tree's name.
        cell: The backend's cell (the sim cell for --video and --show).

    Raises:
        ConfigurationError: The port is in use, or the cell cannot be filmed.
    """

    def __init__(self, args: argparse.Namespace, folder: Path, title: str, cell: Any) -> None:
        self.recorders: list[Recorder] = []
        self._closers: list[Any] = []
        self.server: Any = None
        if args.video:
            video = VideoRecorder(cell, folder, fps=args.video_fps, size=args.video_size)
            self.recorders.append(video)
            self._closers.append(video.close)
        if args.show:
            show = PassiveViewer(cell)
            self.recorders.append(show)
            self._closers.append(show.close)
        if args.view is not None:
            live = LiveView(folder, title, wait_for_client=args.view_wait)
            self.server = ViewServer(LiveSource(live.feed), host=args.view_host or DEFAULT_HOST,
                                     port=args.view).start()
            self.recorders.append(live)
            self._closers.extend([live.close, self.server.close])
            wait = " (waiting for a browser before the first tick)" if args.view_wait else ""
            print(f"bt-run: live view at {self.server.url}{wait}", flush=True)
            if not is_loopback(self.server.host):
                print(f"bt-run: note: the live view serves {self.server.host}: every machine "
                      "that reaches it can follow the run", file=sys.stderr)

    def close(self) -> None:
        """Finish the videos, let open pages receive the end of the run, stop serving."""
        for close in self._closers:
            try:
                close()
            except Exception as exc:  # closing must not hide the run's result
                log.warning("closing the viewer: %s: %s", type(exc).__name__, exc)
