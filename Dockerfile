# One image for every kagami service (docker-compose.yml runs one container per service).
#   docker build -t kagami .        (or: docker-compose build)
# The base is the official Python image. Where no registry is reachable, scripts/ci_compose.sh
# builds a stand-in from Debian packages under the same name, so this file stays as it is.
FROM python:3.11-slim

# GL libraries pyrender loads even offscreen (the renderer draws with Mesa's OSMesa).
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgl1 libxrender1 libosmesa6 libegl1 \
 && rm -rf /var/lib/apt/lists/*

# A virtual environment works the same on the official image and on Debian's python3.
RUN python3 -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYOPENGL_PLATFORM=osmesa \
    KAGAMI_HOME=/opt/kagami \
    KAGAMI_BIND_HOST=0.0.0.0
WORKDIR /opt/kagami

# Dependencies first (a layer that survives code changes). pyrender 0.1.45 pins PyOpenGL 3.1.0,
# which lacks OSMesaCreateContextAttribs: PyOpenGL is upgraded after it, as scripts/setup.sh does.
COPY pyproject.toml ./
RUN python3 -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" > /tmp/requirements.txt \
 && pip install --no-cache-dir --disable-pip-version-check "pyrender==0.1.45" \
 && pip install --no-cache-dir --disable-pip-version-check -r /tmp/requirements.txt \
 && pip install --no-cache-dir --disable-pip-version-check "PyOpenGL==3.1.10"

COPY README.md ./
COPY services services
COPY launch launch
COPY config config
COPY schemas schemas
RUN pip install --no-cache-dir --disable-pip-version-check --no-deps -e . \
 && kagami graph >/dev/null

# Recordings, video folders (replay sources) and CurveZMQ keys are mounted here.
VOLUME ["/data"]
CMD ["kagami", "--help"]
