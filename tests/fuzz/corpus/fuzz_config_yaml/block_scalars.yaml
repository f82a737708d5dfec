simulation:
  serial: |
    two
    lines
  interface_address: >-
    127.0.0.1
log_level: !!str off
