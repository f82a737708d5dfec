modbus: &m
  stale_limit_ms: 300
http: *m
---
x: 1
