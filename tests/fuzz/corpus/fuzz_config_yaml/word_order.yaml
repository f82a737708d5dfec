modbus:
  float_word_order: cdab
  max_connections: 1024
  stale_limit_ms: +10
camera:
  reconnect_initial_ms: 5000
  reconnect_max_ms: 4000
