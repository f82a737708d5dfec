# Alert rules for seamtrackd (loaded by prometheus.yml). Check with
#   promtool check rules alerts.yml
#   promtool test rules alerts_test.yml
groups:
  - name: seamtrack
    interval: 1s
    rules:
      - alert: SeamtrackDown
        expr: up{job="seamtrack"} == 0
        for: 10s
        labels:
          severity: critical
        annotations:
          summary: "seamtrackd on {{ $labels.instance }} is not answering /metrics"
          description: "The service is down or its HTTP port is unreachable; the PLC gets no offsets."

      - alert: SeamtrackCameraDisconnected
        expr: seamtrack_camera_connected == 0
        for: 5s
        labels:
          severity: critical
        annotations:
          summary: "Camera disconnected on {{ $labels.instance }} for more than 5 s"
          description: "Check the camera cable, its power and the GigE network. seamtrackd keeps reconnecting (seamtrack_camera_reconnects_total)."

      - alert: SeamtrackResultNotValid
        expr: seamtrack_result_valid == 0 and on (instance, job) seamtrack_camera_connected == 1
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "No valid seam result for 10 s on {{ $labels.instance }} although the camera is connected"
          description: "The lines are not found: check the lens (dirt, spatter), lighting, focus and that a marked plate is under the camera."

      - alert: SeamtrackEngineStalled
        expr: seamtrack_engine_stalled == 1
        for: 0s
        labels:
          severity: critical
        annotations:
          summary: "Vision engine stalled on {{ $labels.instance }}"
          description: "The engine has been busy on one frame longer than engine.stall_limit_ms; systemd restarts the service when its watchdog expires."

      - alert: SeamtrackFrameRateLow
        expr: seamtrack_frame_rate_hz{stage="engine"} < 20 and on (instance, job) seamtrack_camera_connected == 1
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "Engine frame rate {{ $value | printf \"%.1f\" }} Hz (< 20 Hz) on {{ $labels.instance }}"
          description: "Compare seamtrack_frame_rate_hz{stage=\"camera\"}: if the camera is slow, check exposure and the network; if only the engine is slow, the host is overloaded."

      - alert: SeamtrackLatencyHigh
        expr: histogram_quantile(0.99, sum by (instance, job, le) (rate(seamtrack_capture_to_registers_seconds_bucket[1m]))) > 0.05
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "p99 capture-to-registers latency {{ $value | humanizeDuration }} (> 50 ms) on {{ $labels.instance }}"
          description: "Offsets reach the PLC late; the torch steers on old data."

      - alert: SeamtrackPlcHeartbeatStale
        expr: seamtrack_plc_heartbeat_age_seconds > 5 and on (instance, job) seamtrack_modbus_clients > 0
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "PLC heartbeat {{ $value | humanizeDuration }} old on {{ $labels.instance }}"
          description: "A PLC is connected but has not written its heartbeat register for a minute: its program is stopped or not updating."

      - alert: SeamtrackNoPlcClients
        expr: seamtrack_modbus_clients == 0
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "No PLC connected to seamtrackd's Modbus server on {{ $labels.instance }} for 1 min"
          description: "Check the PLC network, modbus.listen and modbus.allowed_clients (refusals: seamtrack_modbus_connections_total{result=\"refused\"})."

      - alert: SeamtrackCameraBadFrames
        expr: sum by (instance, job) (rate(seamtrack_camera_errors_total{kind=~"stream|rejected"}[1m])) > 1
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "Camera delivers {{ $value | humanize }} bad frames/s on {{ $labels.instance }}"
          description: "Incomplete buffers (packet loss: check the GigE link, jumbo frames, camera.packet_size) or frames of the wrong size/format (camera reconfigured). They are dropped, never steered by."

      - alert: SeamtrackConfigReloadRefused
        expr: seamtrack_config_last_reload_ok == 0
        labels:
          severity: warning
        annotations:
          summary: "Configuration reload refused on {{ $labels.instance }}"
          description: "The configuration file was changed to invalid values and reloaded (SIGHUP); the service runs on with its previous configuration. /status config.last_reload_error names the key. A restart with this file would fail."

      - alert: SeamtrackSpacingMismatch
        expr: seamtrack_spacing_mismatch == 1
        for: 30s
        labels:
          severity: warning
        annotations:
          summary: "Measured line spacing differs from the spacing prior on {{ $labels.instance }} (calibration?)"
          description: "While tracking, the median measured spacing differs from the configured spacing prior (job or engine.expected_spacing_mm) by more than engine.spacing_warning_share. Check the camera calibration (geometry.height_mm, focal_px: was the camera moved or the torch height changed?) and that the loaded job matches the plate (docs/operations.md, Spacing warning)."

      - alert: SeamtrackRecordingFailing
        expr: seamtrack_recording_enabled == 1 and on (instance, job) seamtrack_recording_ok == 0
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "Snapshots cannot be written on {{ $labels.instance }}"
          description: "Disk full or recording.dir unwritable (/status recording.last_error). Steering is not affected; diagnosis snapshots are lost."

      - alert: SeamtrackSequenceRecordingFailed
        expr: seamtrack_sequence_recording_enabled == 1 and on (instance, job) seamtrack_sequence_recording_ok == 0
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "A recording could not be written on {{ $labels.instance }}"
          description: "The last recording (POST /record or the automatic one) failed: disk full, recording.sequences_dir unwritable or the writer too slow (/status recordings.last_error). It was removed; steering is not affected. Clears with the next recording written."
