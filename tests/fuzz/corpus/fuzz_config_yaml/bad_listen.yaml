modbus:
  listen: 127.0.0.1:70000
http:
  listen: [1, 2]
