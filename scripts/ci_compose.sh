#!/usr/bin/env bash
# CI, the docker stage: the whole pipeline from docker-compose.yml, checked from this host.
#   1. Docker: Debian's docker.io and docker-compose (and mmdebstrap) when missing; dockerd started
#      when not running. Where Docker cannot run at all (not root, no apt, dockerd will not start),
#      it says so and skips (exit 0) -- the only reason to skip.
#   2. The base image the Dockerfile names (python:3.11-slim): pulled, or -- no registry is
#      reachable on these machines -- built from Debian packages with mmdebstrap under that name,
#      with this machine's CA certificates (an intercepting proxy) so pip works in the build.
#   3. docker-compose config -q, kagami compose --check, build, up; then from the host
#      `kagami tap skeleton` on the published ports must show skeletons whose traces passed
#      through every stage container; every container must turn healthy.
#   4. The same with CurveZMQ on: a keyed tap gets skeletons, a keyless one nothing; down -v
#      (also on any error).
# Deadlines are generous (a shared 2-core machine); the whole stage takes ~3-6 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
PY=${PYTHON:-python3}
project=${KAGAMI_CI_PROJECT:-kagami-ci}
base_image=$(sed -n 's/^FROM[[:space:]]\+\([^[:space:]]\+\).*/\1/p' Dockerfile | head -1)
say() { echo "ci_compose: $*" >&2; }
skip() { say "SKIPPED: $* -- Docker cannot run here, so the compose stack was not tested"; exit 0; }
t_start=$(date +%s)

# --- 1. Docker ------------------------------------------------------------------------------
need=()
command -v dockerd >/dev/null 2>&1 || need+=(docker.io)
command -v docker-compose >/dev/null 2>&1 || need+=(docker-compose)
command -v mmdebstrap >/dev/null 2>&1 || need+=(mmdebstrap)
if ((${#need[@]})); then
  if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    skip "${need[*]} missing and this is not a root Debian shell (apt-get) that could install them"
  fi
  say "apt-get install ${need[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" iptables >/dev/null
fi
DOCKER=/usr/bin/docker; [ -x "$DOCKER" ] || DOCKER=$(command -v docker)
if ! "$DOCKER" info >/dev/null 2>&1; then
  [ "$(id -u)" = 0 ] || skip "the Docker daemon is not running and only root can start it"
  say "starting dockerd (log: /tmp/kagami-dockerd.log)"
  (nohup dockerd >/tmp/kagami-dockerd.log 2>&1 &)
  for _ in $(seq 60); do "$DOCKER" info >/dev/null 2>&1 && break; sleep 1; done
  "$DOCKER" info >/dev/null 2>&1 || skip "dockerd did not start within 60 s: $(tail -3 /tmp/kagami-dockerd.log | tr '\n' ' ')"
fi
say "docker $("$DOCKER" version --format '{{.Server.Version}}'), $(docker-compose version --short)"

# --- 2. The base image ----------------------------------------------------------------------
if ! "$DOCKER" image inspect "$base_image" >/dev/null 2>&1; then
  if timeout 60 "$DOCKER" pull -q "$base_image" >/dev/null 2>&1; then
    say "pulled $base_image"
  else
    say "no registry reachable: building $base_image locally from Debian packages (mmdebstrap, ~1 min)"
    tar=$(mktemp --suffix=.tar)
    hooks=(--customize-hook='mkdir -p "$1/usr/local/share/ca-certificates"')
    for crt in /usr/local/share/ca-certificates/*.crt; do  # never committed: copied from this machine
      [ -e "$crt" ] && hooks+=("--customize-hook=copy-in $crt /usr/local/share/ca-certificates")
    done
    hooks+=(--customize-hook='chroot "$1" update-ca-certificates')
    timeout 600 mmdebstrap --quiet --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
      "${hooks[@]}" bookworm "$tar"
    "$DOCKER" import --change 'CMD ["python3"]' "$tar" "$base_image" >/dev/null
    rm -f "$tar"
  fi
fi

# --- 3. The stack ---------------------------------------------------------------------------
export KAGAMI_HOME="$root"              # the tools read this checkout's config/
data=$(mktemp -d)
export KAGAMI_DATA="$data"
dc() { docker-compose -p "$project" "$@"; }
down() { dc down -v -t 10 >/dev/null 2>&1 || true; rm -rf "$data"; }
trap down EXIT
docker-compose config -q
KAGAMI_CAMERAS=/data/cameras.yaml docker-compose -f docker-compose.yml -f docker-compose.cameras.yml config -q
"$PY" -m kagami.cli.main compose --check
say "docker build -t kagami:latest . (one image for every service)"
timeout 900 "$DOCKER" build -q --force-rm -t kagami:latest . >/dev/null
# the containers of the stages built in this checkout (a stage still unwritten is left out, said so)
read -r -a stages < <("$PY" - <<'PYEOF'
import sys
from kagami.cli.compose import _container_name
from kagami.runtime.config import Graph
from kagami.runtime.service_main import resolve_rig

graph = Graph.load()
cameras = resolve_rig(graph, None)[0].names
names = []
for spec in graph.services.values():
    if spec.observer:
        continue
    if not spec.built:
        print(f"ci_compose: {spec.name} is not built in this checkout ({spec.module}): not started", file=sys.stderr)
        continue
    names += [_container_name(i) for i in graph.instances(spec, cameras)]
print(" ".join(names))
PYEOF
)
for attempt in 1 2 3; do  # a busy daemon sometimes refuses a first `up` (network or port races)
  say "docker-compose up ${stages[*]} (project $project, attempt $attempt)"
  dc up -d --no-build "${stages[@]}" && break
  [ "$attempt" = 3 ] && { say "FAILED: docker-compose up failed 3 times"; exit 1; }
  dc down -t 10 >/dev/null 2>&1 || true; sleep 5
done
tap_out=$(mktemp)
if ! timeout 240 "$PY" -m kagami.cli.main tap skeleton --json --count 20 --timeout 180 >"$tap_out"; then
  say "FAILED: no skeleton reached the host from the containers"; dc ps >&2; dc logs --tail 40 >&2; exit 1
fi
"$PY" - "$tap_out" <<'EOF'
import json, sys
from kagami.runtime.config import Graph

graph = Graph.load()
lines = [json.loads(line) for line in open(sys.argv[1]) if line.startswith("{")]
seen = {hop[0].split(".")[0] for msg in lines for hop in msg["trace"]}
upstream, todo = set(), [graph.publisher_of("skeleton").name]
while todo:  # every built stage that skeleton is computed from
    name = todo.pop()
    if name not in upstream and graph.service(name).built:
        upstream.add(name)
        todo += [graph.publisher_of(f).name for f in graph.service(name).inputs]
missing = upstream - seen
print(f"ci_compose: {len(lines)} skeletons on the host; their traces passed {', '.join(sorted(seen))}", file=sys.stderr)
if missing:
    sys.exit(f"ci_compose: FAILED: no skeleton passed through {', '.join(sorted(missing))}")
EOF
rm -f "$tap_out"
containers=$(dc ps -q)
for _ in $(seq 80); do  # healthchecks: every container's own heartbeat says running
  states=$(for c in $containers; do "$DOCKER" inspect --format '{{.Name}}={{.State.Health.Status}}' "$c"; done)
  echo "$states" | grep -qv '=healthy$' || break
  sleep 3
done
if echo "$states" | grep -qv '=healthy$'; then
  say "FAILED: not every container is healthy: $(echo $states)"; dc logs --tail 40 >&2; exit 1
fi
say "every container healthy: $(echo $states | sed 's#/##g')"

# --- 4. The same stack with CurveZMQ on: the keyed tap gets skeletons, a keyless one nothing ----
say "again with CurveZMQ: kagami keys, KAGAMI_CURVE=1"
dc down -t 10 >/dev/null 2>&1
KAGAMI_KEYS_DIR="$data/keys" "$PY" -m kagami.cli.main keys >/dev/null
KAGAMI_CURVE=1 dc up -d --no-build "${stages[@]}"
if ! KAGAMI_CURVE=1 KAGAMI_KEYS_DIR="$data/keys" timeout 200 "$PY" -m kagami.cli.main tap skeleton --count 5 \
    --timeout 150 >/dev/null; then
  say "FAILED: with CurveZMQ on, the keyed tap got no skeleton"; dc logs --tail 40 >&2; exit 1
fi
if KAGAMI_CURVE=0 timeout 60 "$PY" -m kagami.cli.main tap skeleton --count 1 --timeout 10 >/dev/null 2>&1; then
  say "FAILED: with CurveZMQ on, a tap without a key received a skeleton"; exit 1
fi
say "CurveZMQ: the keyed tap got skeletons, a keyless one none in 10 s"

# --- 5. A replay in place of the cameras: every container starts at once (no start order), the ----
# first-tick handshake still completes and the finite source ends once its last tick reached the end
n_clip=60
say "a replay in place of the cameras: KAGAMI_SOURCE=video:/data/clip ($n_clip frames of tea, MJPEG)"
dc down -t 10 >/dev/null 2>&1
"$PY" -m kagami.cli.main studio export --scenario tea --frames "$n_clip" --codec mjpg -o "$data/clip" >/dev/null
KAGAMI_SOURCE=video:/data/clip KAGAMI_CAMERAS=/data/clip/cameras.yaml dc up -d --no-build "${stages[@]}"
capture_id=$(dc ps -q capture)
code=$(timeout 240 "$DOCKER" wait "$capture_id" || echo "timeout")
capture_log=$("$DOCKER" logs "$capture_id" 2>&1)
if [ "$code" != 0 ] || ! grep -q "done, $n_clip tick(s) published" <<<"$capture_log" \
    || grep -qE "reported nothing within|did not reach the sinks" <<<"$capture_log"; then
  say "FAILED: the replay did not run to its end through the containers (capture exit $code):"
  echo "$capture_log" | tail -20 >&2; exit 1
fi
say "replay: capture published $n_clip ticks and ended after the last reached the end of the pipeline"
say "passed in $(( $(date +%s) - t_start )) s"
