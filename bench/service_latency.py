#!/usr/bin/python3
"""End-to-end latency of seamtrackd, capture to Modbus registers, on the
simulated GigE camera (in-process Aravis fake camera, real GVSP on loopback).

Starts build/bin/seamtrackd at the given size and frame rate, lets it warm up,
then samples /status every 10 s: each sample's latency p50/p99 covers the last
1000 results (10 s at 100 frames/s), so the samples are disjoint windows of the
run. Prints the median p50, the worst p99, and the frame accounting
(delivered vs expected, camera drops, frames superseded in the engine hand-off).

  bench/service_latency.py [--fps 100] [--seconds 60] [--width 768 --height 576]
"""
import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def get(port, path):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=3) as r:
        return r.read()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fps", type=float, default=100)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--warmup", type=float, default=5)
    ap.add_argument("--width", type=int, default=768)
    ap.add_argument("--height", type=int, default=576)
    ap.add_argument("--bin", default=os.path.join(ROOT, "build", "bin", "seamtrackd"))
    a = ap.parse_args()

    http, modbus = free_port(), free_port()
    cfg = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False)
    cfg.write(f"""
camera: {{ source: sim }}
simulation: {{ frame_rate_hz: {a.fps} }}
geometry: {{ focal_px: 1700, cx: {(a.width - 1) / 2}, cy: {(a.height - 1) / 2}, height_mm: 260,
            pitch_deg: 0, width: {a.width}, height: {a.height} }}
log_level: warn
""")
    cfg.close()
    proc = subprocess.Popen([a.bin, "--config", cfg.name, "--http-listen", f"127.0.0.1:{http}",
                             "--modbus-listen", f"127.0.0.1:{modbus}"])
    try:
        deadline = time.time() + 30
        while True:
            try:
                s = json.loads(get(http, "/status"))
                if s.get("valid"):
                    break
            except OSError:
                pass
            if time.time() > deadline or proc.poll() is not None:
                sys.exit("seamtrackd did not reach a valid result")
            time.sleep(0.2)
        time.sleep(a.warmup)
        first = json.loads(get(http, "/status"))
        t0 = time.time()
        samples = []
        while time.time() - t0 < a.seconds:
            time.sleep(min(10.0, a.seconds - (time.time() - t0)) or 0.01)
            s = json.loads(get(http, "/status"))
            samples.append(s)
        last = samples[-1]
        dur = time.time() - t0
        cpu = os.popen(f"ps -o %cpu= -p {proc.pid}").read().strip()
    finally:
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=15)
        os.unlink(cfg.name)

    delivered = last["camera"]["frames"] - first["camera"]["frames"]
    processed = last["engine"]["frames"] - first["engine"]["frames"]
    dropped = last["camera"]["dropped"] - first["camera"]["dropped"]
    superseded = last["engine"]["superseded"] - first["engine"]["superseded"]
    # Camera frame ids span the frames the camera sent in the window: any id not processed was lost.
    id_span = last["frame_id"] - first["frame_id"]
    p50 = statistics.median(s["latency_ms"]["p50"] for s in samples)
    p99 = max(s["latency_ms"]["p99"] for s in samples)
    print(f"seamtrackd {a.width}x{a.height} at {a.fps:g} frames/s for {dur:.0f} s "
          f"(after {a.warmup:g} s warm-up), exit code {rc}")
    print(f"  camera sent {id_span} frames (frame-id span), delivered {delivered}, processed {processed}; "
          f"camera drops {dropped}, superseded in the hand-off {superseded}, never processed {id_span - processed}")
    print(f"  capture -> registers latency: p50 {p50:.2f} ms (median of {len(samples)} windows), "
          f"p99 {p99:.2f} ms (worst window)")
    print(f"  engine fps {last['fps']['engine']:.2f}, camera fps {last['fps']['camera']:.2f}, "
          f"process CPU {cpu}% (of one core, over its life)")
    print(json.dumps({"fps": a.fps, "seconds": round(dur, 1), "id_span": id_span, "delivered": delivered, "processed": processed,
                      "camera_drops": dropped, "superseded": superseded, "p50_ms": p50, "p99_ms": p99,
                      "windows": [[s["latency_ms"]["p50"], s["latency_ms"]["p99"]] for s in samples]}))
    return 0 if rc == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
