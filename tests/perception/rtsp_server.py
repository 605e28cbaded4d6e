"""A real RTSP server on loopback for the stream tests: GStreamer's gst-rtsp-server (Debian).

Run with the system Python (PyGObject is not in the venv)::

    /usr/bin/python3 tests/perception/rtsp_server.py PORT [--size 320x240] [--fps 15] [--tcp-only]

serves ``rtsp://127.0.0.1:PORT/live`` - a moving videotestsrc pattern, JPEG over RTP
(jpegenc ! rtpjpegpay; rtpjpegpay needs 4:2:0, hence I420), one shared live pipeline for
every client - and prints ``READY rtsp://127.0.0.1:PORT/live`` once the port is listening.
``--tcp-only`` refuses RTP over UDP (like a camera behind a firewall): only RTSP-interleaved
TCP works. SIGTERM/SIGINT stop it.
"""

from __future__ import annotations

import argparse
import signal
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtsp", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtsp, GstRtspServer  # noqa: E402


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("port", type=int)
    parser.add_argument("--size", default="320x240", help="WIDTHxHEIGHT of the frames")
    parser.add_argument("--fps", type=int, default=15)
    parser.add_argument("--tcp-only", action="store_true", help="no RTP over UDP, only interleaved TCP")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    Gst.init(None)
    server = GstRtspServer.RTSPServer()
    server.set_address("127.0.0.1")
    server.set_service(str(args.port))
    factory = GstRtspServer.RTSPMediaFactory()
    factory.set_launch(
        f"( videotestsrc is-live=true pattern=ball ! video/x-raw,format=I420,width={width},height={height},"
        f"framerate={args.fps}/1 ! jpegenc quality=80 ! rtpjpegpay name=pay0 pt=96 )")
    factory.set_shared(True)
    if args.tcp_only:
        factory.set_protocols(GstRtsp.RTSPLowerTrans.TCP)
    server.get_mount_points().add_factory("/live", factory)
    if server.attach(None) == 0:
        print(f"ERROR cannot listen on 127.0.0.1:{args.port}", flush=True)
        return 1
    loop = GLib.MainLoop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        GLib.unix_signal_add(GLib.PRIORITY_DEFAULT, sig, loop.quit)
    print(f"READY rtsp://127.0.0.1:{args.port}/live", flush=True)
    loop.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
