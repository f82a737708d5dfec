# Prometheus scrape configuration for seamtrackd (one robot cell).
# Install: copy to /etc/prometheus/prometheus.yml (or merge the scrape job
# into an existing one) with alerts.yml next to it; check with
#   promtool check config prometheus.yml
global:
  scrape_interval: 15s
  evaluation_interval: 1s     # the seamtrack alerts use short `for:` windows

rule_files:
  - alerts.yml

scrape_configs:
  - job_name: seamtrack
    scrape_interval: 1s       # frame-rate and latency gauges move quickly
    scrape_timeout: 900ms
    metrics_path: /metrics
    scheme: http
    static_configs:
      - targets: ["127.0.0.1:8080"]   # http.listen in /etc/seamtrack/seamtrack.yaml
        labels:
          cell: cell-1                # name the robot cell; one target per seamtrackd
