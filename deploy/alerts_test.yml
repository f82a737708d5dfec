# Unit tests of alerts.yml: `promtool test rules alerts_test.yml` (run from deploy/).
rule_files:
  - alerts.yml

evaluation_interval: 1s

tests:
  # Camera unplugged at t=10s: alert after 5 s, not before.
  - interval: 1s
    input_series:
      - series: 'seamtrack_camera_connected{job="seamtrack", instance="cell"}'
        values: '1x9 0x20'
      - series: 'seamtrack_result_valid{job="seamtrack", instance="cell"}'
        values: '1x9 0x20'
    alert_rule_test:
      - eval_time: 13s
        alertname: SeamtrackCameraDisconnected
        exp_alerts: []
      - eval_time: 16s
        alertname: SeamtrackCameraDisconnected
        exp_alerts:
          - exp_labels: {severity: critical, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "Camera disconnected on cell for more than 5 s"
              description: "Check the camera cable, its power and the GigE network. seamtrackd keeps reconnecting (seamtrack_camera_reconnects_total)."
      # Invalid results while the camera is down are the camera alert's business.
      - eval_time: 25s
        alertname: SeamtrackResultNotValid
        exp_alerts: []

  # Camera connected, no valid result from t=5s: alert after 10 s.
  - interval: 1s
    input_series:
      - series: 'seamtrack_camera_connected{job="seamtrack", instance="cell"}'
        values: '1x30'
      - series: 'seamtrack_result_valid{job="seamtrack", instance="cell"}'
        values: '1x4 0x26'
    alert_rule_test:
      - eval_time: 12s
        alertname: SeamtrackResultNotValid
        exp_alerts: []
      - eval_time: 16s
        alertname: SeamtrackResultNotValid
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "No valid seam result for 10 s on cell although the camera is connected"
              description: "The lines are not found: check the lens (dirt, spatter), lighting, focus and that a marked plate is under the camera."

  # Engine stalled, frame rate dropping.
  - interval: 1s
    input_series:
      - series: 'seamtrack_engine_stalled{job="seamtrack", instance="cell"}'
        values: '0x4 1x10'
      - series: 'seamtrack_camera_connected{job="seamtrack", instance="cell"}'
        values: '1x30'
      - series: 'seamtrack_frame_rate_hz{job="seamtrack", instance="cell", stage="engine"}'
        values: '30x4 12x25'
      - series: 'seamtrack_frame_rate_hz{job="seamtrack", instance="cell", stage="camera"}'
        values: '30x30'
    alert_rule_test:
      - eval_time: 3s
        alertname: SeamtrackEngineStalled
        exp_alerts: []
      - eval_time: 6s
        alertname: SeamtrackEngineStalled
        exp_alerts:
          - exp_labels: {severity: critical, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "Vision engine stalled on cell"
              description: "The engine has been busy on one frame longer than engine.stall_limit_ms; systemd restarts the service when its watchdog expires."
      - eval_time: 20s
        alertname: SeamtrackFrameRateLow
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell, stage: engine}
            exp_annotations:
              summary: "Engine frame rate 12.0 Hz (< 20 Hz) on cell"
              description: "Compare seamtrack_frame_rate_hz{stage=\"camera\"}: if the camera is slow, check exposure and the network; if only the engine is slow, the host is overloaded."

  # Latency: 30 frames/s, all in the 0.1 s bucket -> p99 > 50 ms for a minute.
  - interval: 1s
    input_series:
      - series: 'seamtrack_capture_to_registers_seconds_bucket{job="seamtrack", instance="cell", le="0.01"}'
        values: '0x200'
      - series: 'seamtrack_capture_to_registers_seconds_bucket{job="seamtrack", instance="cell", le="0.05"}'
        values: '0x200'
      - series: 'seamtrack_capture_to_registers_seconds_bucket{job="seamtrack", instance="cell", le="0.1"}'
        values: '0+30x200'
      - series: 'seamtrack_capture_to_registers_seconds_bucket{job="seamtrack", instance="cell", le="+Inf"}'
        values: '0+30x200'
    alert_rule_test:
      - eval_time: 30s
        alertname: SeamtrackLatencyHigh
        exp_alerts: []
      - eval_time: 150s
        alertname: SeamtrackLatencyHigh
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "p99 capture-to-registers latency 99.5ms (> 50 ms) on cell"
              description: "Offsets reach the PLC late; the torch steers on old data."

  # PLC: connected but heartbeat stale, then gone.
  - interval: 1s
    input_series:
      - series: 'seamtrack_modbus_clients{job="seamtrack", instance="cell"}'
        values: '1x90 0x90'
      - series: 'seamtrack_plc_heartbeat_age_seconds{job="seamtrack", instance="cell"}'
        values: '0.1x10 0+1x170'
    alert_rule_test:
      - eval_time: 60s
        alertname: SeamtrackPlcHeartbeatStale
        exp_alerts: []
      - eval_time: 80s
        alertname: SeamtrackPlcHeartbeatStale
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "PLC heartbeat 1m 9s old on cell"
              description: "A PLC is connected but has not written its heartbeat register for a minute: its program is stopped or not updating."
      - eval_time: 80s
        alertname: SeamtrackNoPlcClients
        exp_alerts: []
      - eval_time: 160s
        alertname: SeamtrackNoPlcClients
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "No PLC connected to seamtrackd's Modbus server on cell for 1 min"
              description: "Check the PLC network, modbus.listen and modbus.allowed_clients (refusals: seamtrack_modbus_connections_total{result=\"refused\"})."

  # Scrape failing.
  - interval: 1s
    input_series:
      - series: 'up{job="seamtrack", instance="cell"}'
        values: '1x5 0x20'
    alert_rule_test:
      - eval_time: 20s
        alertname: SeamtrackDown
        exp_alerts:
          - exp_labels: {severity: critical, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "seamtrackd on cell is not answering /metrics"
              description: "The service is down or its HTTP port is unreachable; the PLC gets no offsets."

  # Configuration reload refused at t=5s: alert at once; fixed at t=15s: gone.
  - interval: 1s
    input_series:
      - series: 'seamtrack_config_last_reload_ok{job="seamtrack", instance="cell"}'
        values: '1x4 0x10 1x10'
    alert_rule_test:
      - eval_time: 3s
        alertname: SeamtrackConfigReloadRefused
        exp_alerts: []
      - eval_time: 6s
        alertname: SeamtrackConfigReloadRefused
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "Configuration reload refused on cell"
              description: "The configuration file was changed to invalid values and reloaded (SIGHUP); the service runs on with its previous configuration. /status config.last_reload_error names the key. A restart with this file would fail."
      - eval_time: 20s
        alertname: SeamtrackConfigReloadRefused
        exp_alerts: []

  # Spacing 20% off the prior from t=5s (the service's median window already filters
  # single frames): alert after 30 s; one blip of mismatch (t=50..55s) never fires.
  - interval: 1s
    input_series:
      - series: 'seamtrack_spacing_mismatch{job="seamtrack", instance="cell"}'
        values: '0x4 1x40 0x5'
      - series: 'seamtrack_spacing_mismatch{job="seamtrack", instance="blip"}'
        values: '0x49 1x5 0x20'
    alert_rule_test:
      - eval_time: 30s
        alertname: SeamtrackSpacingMismatch
        exp_alerts: []
      - eval_time: 40s
        alertname: SeamtrackSpacingMismatch
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "Measured line spacing differs from the spacing prior on cell (calibration?)"
              description: "While tracking, the median measured spacing differs from the configured spacing prior (job or engine.expected_spacing_mm) by more than engine.spacing_warning_share. Check the camera calibration (geometry.height_mm, focal_px: was the camera moved or the torch height changed?) and that the loaded job matches the plate (docs/operations.md, Spacing warning)."
      - eval_time: 60s
        alertname: SeamtrackSpacingMismatch
        exp_alerts: []

  # Snapshot writes failing from t=60s (disk full): alert after 5 min; recording off: never.
  - interval: 1m
    input_series:
      - series: 'seamtrack_recording_enabled{job="seamtrack", instance="cell"}'
        values: '1x12'
      - series: 'seamtrack_recording_ok{job="seamtrack", instance="cell"}'
        values: '1 0x11'
      - series: 'seamtrack_recording_enabled{job="seamtrack", instance="off"}'
        values: '0x12'
      - series: 'seamtrack_recording_ok{job="seamtrack", instance="off"}'
        values: '0x12'
    alert_rule_test:
      - eval_time: 4m
        alertname: SeamtrackRecordingFailing
        exp_alerts: []
      - eval_time: 7m
        alertname: SeamtrackRecordingFailing
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "Snapshots cannot be written on cell"
              description: "Disk full or recording.dir unwritable (/status recording.last_error). Steering is not affected; diagnosis snapshots are lost."

  # A recording failed at t=60s (disk full): alert after 1 min; recordings off: never.
  - interval: 30s
    input_series:
      - series: 'seamtrack_sequence_recording_enabled{job="seamtrack", instance="cell"}'
        values: '1x10'
      - series: 'seamtrack_sequence_recording_ok{job="seamtrack", instance="cell"}'
        values: '1 1 0x8'
      - series: 'seamtrack_sequence_recording_enabled{job="seamtrack", instance="off"}'
        values: '0x10'
      - series: 'seamtrack_sequence_recording_ok{job="seamtrack", instance="off"}'
        values: '0x10'
    alert_rule_test:
      - eval_time: 90s
        alertname: SeamtrackSequenceRecordingFailed
        exp_alerts: []
      - eval_time: 150s
        alertname: SeamtrackSequenceRecordingFailed
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "A recording could not be written on cell"
              description: "The last recording (POST /record or the automatic one) failed: disk full, recording.sequences_dir unwritable or the writer too slow (/status recordings.last_error). It was removed; steering is not affected. Clears with the next recording written."

  # 3 rejected frames a second for 2 minutes: bad-frames alert after 1 min of it.
  - interval: 15s
    input_series:
      - series: 'seamtrack_camera_errors_total{job="seamtrack", instance="cell", kind="rejected"}'
        values: '0 0 0 0 45+45x8'
      - series: 'seamtrack_camera_errors_total{job="seamtrack", instance="cell", kind="stream"}'
        values: '0x12'
    alert_rule_test:
      - eval_time: 1m
        alertname: SeamtrackCameraBadFrames
        exp_alerts: []
      - eval_time: 3m
        alertname: SeamtrackCameraBadFrames
        exp_alerts:
          - exp_labels: {severity: warning, job: seamtrack, instance: cell}
            exp_annotations:
              summary: "Camera delivers 3 bad frames/s on cell"
              description: "Incomplete buffers (packet loss: check the GigE link, jumbo frames, camera.packet_size) or frames of the wrong size/format (camera reconfigured). They are dropped, never steered by."
