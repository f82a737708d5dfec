camera:
  source: 192.168.1.20
  exposure_us: 2500
  roi: {x: 16, y: 8, width: 768, height: 576}
modbus:
  listen: 0.0.0.0:502
  allowed_clients: [192.168.1.10, 192.168.1.11]
log_level: debug
