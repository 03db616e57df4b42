"""An RTSP server on loopback for the video tests: GStreamer's rtsp-server (Debian gir1.2-gst-rtsp-server-1.0)
serving the H.264 stream of a Matroska file as a camera would, without re-encoding it, so the frames a client
decodes are the file's. Run with Debian's python3 (python3-gi): `python3 rtsp_server.py FILE.mkv`; it prints
`rtsp://127.0.0.1:PORT/stream` once it listens and serves until killed."""
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: rtsp_server.py FILE.mkv")
    Gst.init(None)
    server = GstRtspServer.RTSPServer()
    server.set_address("127.0.0.1")
    server.set_service("0")  # any free port
    factory = GstRtspServer.RTSPMediaFactory()
    path = sys.argv[1].replace("\\", "\\\\").replace('"', '\\"')
    factory.set_launch(f'( filesrc location="{path}" ! matroskademux ! rtph264pay name=pay0 pt=96 )')
    factory.set_shared(False)  # every client gets the stream from its first frame
    server.get_mount_points().add_factory("/stream", factory)
    if server.attach(None) == 0:
        sys.exit("rtsp_server.py: cannot listen on 127.0.0.1")
    print(f"rtsp://127.0.0.1:{server.get_bound_port()}/stream", flush=True)
    GLib.MainLoop().run()


if __name__ == "__main__":
    main()
