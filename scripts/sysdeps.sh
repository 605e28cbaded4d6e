#!/usr/bin/env bash
# Installs the Debian packages the tests need when they are missing and the machine allows it.
set -u
need=()
command -v ffmpeg >/dev/null 2>&1 || need+=(ffmpeg)
# bc: PX4 SITL's start script uses it for the speed factor (the sitl test tier)
command -v bc >/dev/null 2>&1 || need+=(bc)
command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ] || need+=(chromium)
# gst-rtsp-server for tests/perception/test_video_rtsp.py, driven by the system Python (PyGObject)
gst_rtsp="import gi; gi.require_version('Gst', '1.0'); gi.require_version('GstRtspServer', '1.0')
from gi.repository import Gst, GstRtspServer
Gst.init(None)
assert all(Gst.ElementFactory.find(e) for e in ('videotestsrc', 'jpegenc', 'rtpjpegpay'))"
/usr/bin/python3 -c "$gst_rtsp" >/dev/null 2>&1 ||
  need+=(python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-plugins-base gstreamer1.0-plugins-good)
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing Debian packages: ${need[*]}"
  apt-get install -y -q "${need[@]}" >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q "${need[@]}" >/dev/null; } || echo "could not install ${need[*]}; tests that need them will skip (or fail under CI=true)"
else
  echo "missing ${need[*]}: install them (apt-get install ${need[*]}); tests that need them will skip"
fi
exit 0
