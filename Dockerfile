# gustguard dashboard, demo mode: the built-in simulator flying a small survey, over and over, in the seed's wind.
#   docker build -t gustguard .
#   docker run --rm -p 8000:8000 -v gustguard-logs:/home/gustguard/logs gustguard
# then open the login URL it prints (http://127.0.0.1:8000/?token=…, with your host port if you
# mapped another one; viewers open it without the token; fix the token with -e GUSTGUARD_TOKEN=…).
# One public port: the page, the API and the 3D view (proxied at /viser/), so any host port works.
#
# Reproducible: a dated Debian base image and Debian's own Python (CI rebuilds that base from
# Debian's packages: .ci/docker-base), and every Python package pinned by .ci/docker-constraints.txt
# (written by .ci/docker-lock.py from the environment the tests passed in).
FROM debian:bookworm-20250520-slim

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends python3 python3-venv \
 && rm -rf /var/lib/apt/lists/*

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/venv/bin:$PATH
WORKDIR /opt/gustguard

# Dependencies first, exactly as locked: this layer is rebuilt only when they change.
COPY pyproject.toml ./
COPY .ci/docker-constraints.txt ./constraints.txt
RUN python3 -m venv /opt/venv \
 && python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" \
      > requirements.txt \
 && pip install -c constraints.txt -r requirements.txt setuptools

# Then the code (static/ is found next to app/, hence the editable install).
COPY README.md ./
COPY sim ./sim
COPY app ./app
COPY static ./static
RUN pip install --no-deps --no-build-isolation -e . \
 && useradd --create-home --uid 1000 gustguard
USER gustguard

ENV NUMBA_CACHE_DIR=/home/gustguard/.numba-cache
# Compile the numba kernels once at build time, not at every start: the live loop's tick, the
# compiled hover loop behind `gustguard fly`, and the sweep's four flights in lanes (a few minutes of
# CPU from cold; the sweep's 4 cases of one seed and wind fly in lanes).
RUN python -c "from app.live.flight import SimFlightLoop; v = SimFlightLoop().vehicle; [v.tick() for _ in range(20)]" \
 && gustguard fly --duration 5.5 --compensation on > /dev/null \
 && gustguard sweep --wind-speed 2 --turbulence sines --seeds 1 --h 30 --c 0.5,1,1.5 --compensation off,on \
      --duration 5.5 --workers 1 --json > /dev/null

# The flight recorder's folder (gustguard serve --log-dir / $GUSTGUARD_LOG_DIR): a volume, so
# that a named volume (-v gustguard-logs:/home/gustguard/logs) keeps the flights across --rm.
ENV GUSTGUARD_LOG_DIR=/home/gustguard/logs \
    GUSTGUARD_PORT=8000
RUN mkdir -p /home/gustguard/logs
VOLUME ["/home/gustguard/logs"]

# 8000: page + API + 3D view (/viser/, relayed by the app to the viser server on 8080, which
# need not be published).
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=5s --start-period=30s \
  CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/api/health' % os.environ['GUSTGUARD_PORT'], timeout=4)"
# the demo: a small survey flown over and over (README: Docker); an operator's abort ends it
CMD ["sh", "-c", "exec gustguard serve --host 0.0.0.0 --port \"$GUSTGUARD_PORT\" --viser-port 8080 --demo-survey"]
