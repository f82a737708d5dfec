camera:
  loop: yes please
  buffers: 8.5
  roi: [1, 2]
log_level: {a: b}
