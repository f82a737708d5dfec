camera:
  source: "file:/data/run 1"
  loop: false
  frame_rate_hz: 25
engine:
  torch_row: 400.5
  seed: 18446744073709551615
  threads: 2
  stall_limit_ms: 1000
http: {listen: "localhost:8081", max_request_bytes: 65536, snapshot_quality: 95}
