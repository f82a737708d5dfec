camera: &a {roi: *a}
modbus:
  allowed_clients: &b [x, *b]
