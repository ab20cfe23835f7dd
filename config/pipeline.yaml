# The process graph of kagami (docs/design.md §2), described once. The launcher (`kagami up`), the tools
# (`tap`, `status`, `graph`) and the compose file all follow this file.
#
# Each service: the module whose `run(node, ctx)` it runs, the host it runs on, its outputs (topic
# families, each bound on its own port by exactly one publisher), its inputs (topic families it
# subscribes to; `latest` keeps the newest per topic and counts drops, `queue` keeps them all) and
# its options (checked against the module's OPTIONS: an unknown key is refused).
#
# A service with no per-tick output read by nobody (the renderer) ends the pipeline; the families
# `sink_families()` finds are what a source's `rate: max` flow control follows. `role: observer`
# (the recorder) and `role: viewer` (the live view) read without being read: they end nothing.
# `nice: N` (0-19) runs a service's processes at that CPU niceness: higher yields the CPU to the others.
# `opencv_threads: N` (top level, or per service) sizes OpenCV's worker pool in each process; 0 is
# OpenCV's default (one per core). 1 keeps a stage on one core: on 2 cores the pool's idle workers
# cost the tracker a third more CPU for no gain in latency (`kagami bench pipeline --source video`).
# Per-camera families publish `<family>/<camera>` (e.g. frames/cam0). A service with
# `replicas: per_camera` runs one process per camera; replica k binds port + 100*k.
# Environment overrides (compose, several hosts):
#   KAGAMI_HOST_<SERVICE>   host other services connect to (e.g. KAGAMI_HOST_BLOB_TRACKER=gpu-box)
#   KAGAMI_BIND_HOST        interface services bind on (0.0.0.0 in containers)
#   KAGAMI_ENDPOINT_<FAMILY> comma-separated endpoints to connect to for a topic family
cameras: cameras/studio.yaml   # relative to this file
bind_host: 127.0.0.1
heartbeat_s: 1.0
liveness_s: 10.0   # a service silent this long (stopped, deadlocked) is killed and restarted by `kagami up`
opencv_threads: 1
max_message_bytes: 67108864   # ZMQ_MAXMSGSIZE: a larger frame is not sent, and refused (counted) on receipt
security:                     # who may connect (docs/deploy.md); KAGAMI_CURVE=1 turns it on without editing
  curve: false                # true: CurveZMQ on every socket; only keys in <keys>/public_keys may connect
  keys: ../keys               # written by `kagami keys` (relative to this file); KAGAMI_KEYS_DIR overrides
  clients: [tap, ops]         # key pairs for tools (tap, status, accuracy, record); KAGAMI_CLIENT picks one

services:
  capture:
    module: kagami.capture.service
    host: 127.0.0.1
    status_port: 5690
    outputs:
      frames: {port: 5600, per_camera: true, hwm: 8}
      truth: {port: 5601}
    options: {source: synthetic, scenario: tea}

  blob-tracker:
    module: kagami.blob_tracker.service
    host: 127.0.0.1
    replicas: single
    status_port: 5691
    inputs:
      frames: {policy: latest}
    outputs:
      blobs: {port: 5610, per_camera: true}
      markers: {port: 5611, per_camera: true}

  triangulator:
    module: kagami.triangulator.service
    host: 127.0.0.1
    status_port: 5692
    inputs:
      blobs: {policy: latest}           # a lagging join drops whole old views, not seconds of backlog
      markers: {policy: latest}
    outputs:
      effectors: {port: 5620}

  affordance-engine:
    module: kagami.affordance_engine.service
    host: 127.0.0.1
    status_port: 5693
    inputs:
      effectors: {policy: latest}
    outputs:
      targets: {port: 5630}
      scene: {port: 5631}
      events: {port: 5632, per_tick: false}

  pose-synthesiser:
    module: kagami.pose_synthesiser.service
    host: 127.0.0.1
    status_port: 5694
    inputs:
      targets: {policy: latest}
      effectors: {policy: latest}
    outputs:
      skeleton: {port: 5640}

  renderer:
    module: kagami.renderer.service
    host: 127.0.0.1
    status_port: 5695
    inputs:
      skeleton: {policy: latest}
      scene: {policy: latest}
      frames: {policy: latest}          # renders the room at each tick while skeleton and scene are down
    outputs:
      view: {port: 5650, hwm: 4}        # the rendered room per tick (JPEG): the end of the pipeline

  live-view:                          # the web page: http://127.0.0.1:8080/ (a process of its own)
    module: kagami.renderer.live_service
    host: 127.0.0.1
    role: viewer                        # shows what the pipeline made; `view` stays the pipeline's end
    status_port: 5697
    inputs:
      view: {policy: latest}
      frames: {policy: latest}
      blobs: {policy: latest}           # a lagging join drops whole old views, not seconds of backlog
      markers: {policy: latest}
      scene: {policy: latest}
      events: {policy: queue}
    options: {web_port: 8080}

  recorder:                           # `kagami up --record FILE.mcap`, `kagami record`
    module: kagami.recorder.service
    host: 127.0.0.1
    role: observer                      # reads every family (queued), ends no pipeline, runs only when asked
    status_port: 5696
    options: {output: null, topics: null}
