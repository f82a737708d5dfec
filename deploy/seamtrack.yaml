# seamtrackd configuration. Every key is listed here with its default value:
# delete a key (or the whole file) to get the default. Unknown keys, duplicate
# keys and wrong types are refused at start, with the file, line and key named.
# Command-line flags override this file (seamtrackd --help); check the result
# with `seamtrackd --config /etc/seamtrack/seamtrack.yaml --print-config`.
# Installed as /etc/seamtrack/seamtrack.yaml (see deploy/README.md).

camera:
  # Frame source: sim (the built-in simulated GigE camera, see `simulation`),
  # an IPv4 address (192.168.1.20) or an Aravis device id (Basler-12345) of a
  # GigE Vision camera, or file:PATH (a dataset folder, image folder or video).
  source: sim
  # GenICam PixelFormat requested from a GigE camera.
  pixel_format: Mono8
  # Exposure time in microseconds, (0, 10000000]; -1 leaves the camera's value.
  exposure_us: -1
  # Analog gain (camera units, usually dB), [0, 1000]; -1 leaves the camera's value.
  gain: -1
  # Acquisition frame rate in Hz, (0, 1000]; -1 leaves the camera's value
  # (file: sources then play at their own rate). --fps sets this for cameras and files.
  frame_rate_hz: -1
  # Sensor region of interest in sensor pixels. width and height 0 = the
  # geometry's frame size (geometry.width x geometry.height) at the sensor's
  # top-left corner (x, y must then be 0). When set, width x height must equal
  # geometry.width x geometry.height (the engine is calibrated for that image).
  # A frame of any other size is refused as a fault.
  roi: {x: 0, y: 0, width: 0, height: 0}
  # GigE stream packet size in bytes, 576..16384; 0 negotiates it automatically.
  packet_size: 0
  # Stream buffers queued in Aravis, 2..64.
  buffers: 8
  # No frame for this long while streaming = camera lost (reconnect), 1..600000 ms.
  frame_timeout_ms: 500
  # Reconnect back-off: first wait, doubled after each failed attempt up to the
  # maximum, 1..600000 ms, reconnect_initial_ms <= reconnect_max_ms.
  reconnect_initial_ms: 250
  reconnect_max_ms: 4000
  # file: sources start again at the end (false: stop at the last frame).
  loop: true

# The simulated camera (camera.source: sim): an Aravis fake GigE Vision camera
# inside the process serving scene-generator frames rendered with `geometry`.
simulation:
  # Frames per second served, (0, 1000]; --fps sets this when the source is sim.
  frame_rate_hz: 30
  # IPv4 address the fake camera's GVCP/GVSP sockets bind to.
  interface_address: 127.0.0.1
  # Camera serial number (its Aravis device id is built from it).
  serial: SEAMTRACK-SIM
  # Frames rendered at start and served in a loop, 1..1000.
  ring_frames: 48
  # Lateral sway of the path over one ring in mm, >= 0 (0 = still).
  wobble_mm: 1.5
  # Random seed of the scene (integer >= 0).
  seed: 7
  # Calibration line -> groove spacing on the plate in mm, > 0.
  line_spacing_mm: 35
  # Lateral position of the calibration line under the lens in mm.
  calibration_x_mm: -17
  # Path direction against the travel direction in degrees, (-45, 45).
  heading_deg: 0
  # Groove appearance: engraved (a thin dark line) or bevel (a bevel band and gap).
  groove: engraved
  # Plate nuisances, each 0..1: rust patches, scratches, glare blobs, flame glare and sparks.
  rust: 0.5
  scratches: 0.5
  glare: 0.3
  flame: 0
  # Sensor noise standard deviation in grey levels, 0..128.
  noise_sigma: 4

# The camera above the plate (pinhole model) and the size of the frames the
# engine receives. Calibrate these for the real camera: seamtrack calibrate
# (docs/commissioning.md).
geometry:
  # Focal length in pixels, > 0.
  focal_px: 1700
  # Principal point in pixels (the image centre is (width-1)/2, (height-1)/2).
  cx: 383.5
  cy: 287.5
  # Lens to plate distance along the vertical in mm, > 0.
  height_mm: 260
  # Camera tilt in degrees, (-60, 60): 0 = straight down, > 0 = tilted forward.
  # The horizon must stay outside the image.
  pitch_deg: 0
  # Frame size in pixels, 16..8192 each.
  width: 768
  height: 576
  # Lens distortion of the raw frames (OpenCV's model: radial k1, k2, k3,
  # tangential p1, p2; finite numbers), as `seamtrack calibrate --write` writes
  # them with the lines above. When any is non-zero the service undistorts every
  # frame before the engine (one remap with maps made at start), onto a pinhole
  # with focal_px, cx, cy above; all 0 = no correction at all.
  k1: 0
  k2: 0
  p1: 0
  p2: 0
  k3: 0

engine:
  # Prior of the calibration-to-groove spacing in mm, > 0 (the PLC may override it).
  expected_spacing_mm: 35
  # Width of that prior relative to the spacing, (0, 1].
  spacing_sigma_rel: 0.12
  # Widest calibration line or engraved groove on the plate, edge to edge, in mm,
  # (0, 10]: the engine reports the centre of a line up to this wide; a wider
  # band is read as a bevel, whose edge facing the calibration line is the groove.
  max_line_width_mm: 1.6
  # Widest bevel band on the plate, plate edge to kerf, in mm, (0, 40]: the engine
  # looks this far left of the band's far edge for the edge facing the calibration
  # line (at most 0.35 of the spacing).
  max_bevel_width_mm: 13
  # Image row of the torch where offsets are reported, < geometry.height;
  # negative = the bottom row.
  torch_row: -1
  # Plate travel per frame in mm, [0, 1000], used when the PLC gives no travel speed.
  travel_mm_per_frame: 1.5
  # Random seed of the detector and tracker (integer >= 0).
  seed: 1
  # OpenCV threads used by the engine, 1..64.
  threads: 1
  # Both lines at least this confidence, [0, 1], for a valid result (the valid
  # bit): job 0's confidence threshold (a job sets its own).
  min_confidence: 0.5
  # The engine busy on one frame for longer = stalled (fault; the systemd
  # watchdog is then no longer fed), 10..600000 ms.
  stall_limit_ms: 500
  # Spacing self-check (docs/operations.md, "Spacing warning"): while tracking, the
  # median measured spacing over the last spacing_warning_frames valid, confident
  # frames is compared with the spacing prior in force; off by more than this
  # share, (0, 1], is a calibration warning (seamtrack_spacing_mismatch, /status).
  spacing_warning_share: 0.1
  # Frames in that median, 3..100000: the warning needs at least half of them
  # off, so one odd frame never raises it.
  spacing_warning_frames: 30

# Modbus TCP server for the robot's PLC (register map: docs/registers.md).
modbus:
  # HOST:PORT to listen on; HOST an IPv4 address (0.0.0.0 = all interfaces)
  # or localhost. Plants usually use the PLC network interface and port 502.
  # Port 0 = an ephemeral port chosen by the OS (tests only).
  listen: "127.0.0.1:1502"
  # Results older than this are published as not valid, 10..10000 ms.
  stale_limit_ms: 200
  # Simultaneous client connections, 1..1024; more are refused.
  max_connections: 16
  # Word order of the float32 registers: abcd (high word first) or cdab (low word first).
  float_word_order: abcd
  # IPv4 addresses allowed to connect; an empty list allows everyone.
  allowed_clients: []

# HTTP server: /metrics (Prometheus), /snapshot.jpg, /status, /healthz, /.
http:
  # HOST:PORT to listen on (same rules as modbus.listen; must differ from it).
  listen: "127.0.0.1:8080"
  # Simultaneous connections, 1..1024; more are refused.
  max_connections: 32
  # A request must arrive completely within this time, 1..600000 ms.
  request_timeout_ms: 5000
  # Largest request accepted (request line + headers), 512..1048576 bytes.
  max_request_bytes: 8192
  # JPEG quality of /snapshot.jpg, 1..100.
  snapshot_quality: 80
  # Write endpoints (POST /record, the live page's Record button). Refused with
  # 403 unless allow_write is true, and then from any address not in
  # write_allowed_clients (IPv4 literals, as modbus.allowed_clients; empty =
  # everyone); more than one per write_min_interval_ms (0..3600000) gets 429.
  allow_write: false
  write_allowed_clients: ["127.0.0.1"]
  write_min_interval_ms: 2000

# Snapshots to disk for later diagnosis: the frame whose result turned from
# valid to not valid, and optionally one every `every_ms`. JPEG files named
# seamtrack-<UTC time>-seq<sequence>-<invalid|periodic>.jpg, the newest `keep`
# kept. A failed write (disk full, folder unwritable) is counted
# (seamtrack_recording_ok 0) and logged; the service goes on without it.
# These keys, log_level and http.snapshot_quality change on SIGHUP
# (systemctl reload); every other key needs a restart.
recording:
  dir: ""                # "" = off; under systemd: /var/lib/seamtrack/snapshots
  on_invalid: true
  every_ms: 0            # 0 = not periodic; else 100..86400000
  min_interval_ms: 1000  # at most one on_invalid file per this long
  keep: 200              # 1..100000
  # Recordings in the dataset format (docs/operations.md, "Recording and
  # replaying"): one folder per recording in sequences_dir ("" = off; under
  # systemd /var/lib/seamtrack/recordings) with meta.json, frames/NNNNNN.png,
  # results.csv and the engine's start state; replayed by
  # `seamtrackd --camera file:DIR` and `seamtrack eval DIR`.
  sequences_dir: ""
  pretrigger_s: 2           # frames before the trigger kept in memory, 0..60 s ...
  pretrigger_mb: 64         # ... in at most this many MB (0 = none), 0..4096
  max_seconds: 60           # longest POST /record?seconds=N, (0, 3600]
  sequence_on_invalid: false  # also record around each valid -> not valid
  sequence_after_s: 2       # ... until this long after it, 0..600 s
  sequences_keep: 20        # newest recordings kept, 1..10000
  sequences_max_mb: 2048    # and at most this much disk, 1..10000000 MB

# Log level: trace, debug, info, warn, error, critical or off.
log_level: info

# Jobs, one per plate and groove type (docs/operations.md, "Jobs"): the PLC loads
# one by writing its number to register 70 (docs/registers.md); the engine
# re-detects on the next frame. Job 0 is the engine settings above (name
# "default"); the list holds jobs 1, 2, ... (at most 255). A job sets:
#   name                 what the plant calls it, unique (shown on /status and the live page)
#   expected_spacing_mm  the spacing prior of this plate type, > 0
#   spacing_sigma_rel    the prior's width, relative, (0, 1]
#   groove               auto (the detector tells an engraved line from a bevel by
#                        its width), engraved (bevel edge search off) or bevel
#   line_order           right: the groove right of the calibration line in the
#                        image; left: mirrored (the frame is flipped for the engine
#                        and the results mapped back; offsets stay + = right in the image)
#   torch_row            image row of the torch, < geometry.height; negative = bottom row
#   min_confidence       both lines at least this for a valid result, [0, 1]
# A key a job leaves out is job 0's value. Changing the list needs a restart.
# Example:
#   jobs:
#     - {name: "S355 20mm V", expected_spacing_mm: 40, groove: bevel}
#     - {name: "mirrored cell B", expected_spacing_mm: 35, line_order: left, torch_row: 500, min_confidence: 0.6}
jobs: []
