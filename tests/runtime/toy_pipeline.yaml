# A two-stage graph of toy services for the runtime's process-level tests.
cameras: ../../config/cameras/studio.yaml
heartbeat_s: 0.25
services:
  ticker:
    module: toy_ticker
    status_port: 15690
    outputs:
      ticks: {port: 15600}
    options: {rate_hz: 50}
  echo:
    module: toy_echo
    status_port: 15691
    inputs:
      ticks: {policy: queue}
    outputs:
      echoes: {port: 15610}
