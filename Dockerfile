# gustguard dashboard, demo mode: the built-in simulator hovering in the seed's wind.
#   docker build -t gustguard .
#   docker run --rm -p 8000:8000 -p 8080:8080 gustguard
# then open the login URL it prints (http://127.0.0.1:8000/?token=…; viewers open it without the token;
# fix the token with -e GUSTGUARD_TOKEN=…). The 3D view is served on port 8080 and embedded in the page.
# Flight logs go to /home/gustguard/logs: keep them with -v gustguard-logs:/home/gustguard/logs.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /opt/gustguard

# Dependencies first: this layer is rebuilt only when pyproject.toml changes.
COPY pyproject.toml ./
RUN python -c "import subprocess, sys, tomllib; \
deps = tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']; \
subprocess.check_call([sys.executable, '-m', 'pip', 'install', *deps])"

# Then the code (static/ is found next to app/, hence the editable install).
COPY README.md ./
COPY sim ./sim
COPY app ./app
COPY static ./static
RUN pip install --no-deps -e . \
 && useradd --create-home --uid 1000 gustguard
USER gustguard

# Compile the simulator's numba kernels once at build time, not at every start.
ENV NUMBA_CACHE_DIR=/home/gustguard/.numba-cache
RUN python -c "from app.flight import SimFlightLoop; v = SimFlightLoop().vehicle; [v.tick() for _ in range(20)]"

# The flight recorder's folder (gustguard serve --log-dir / $GUSTGUARD_LOG_DIR)
ENV GUSTGUARD_LOG_DIR=/home/gustguard/logs
RUN mkdir -p /home/gustguard/logs
VOLUME ["/home/gustguard/logs"]

EXPOSE 8000 8080
HEALTHCHECK --interval=15s --timeout=5s --start-period=30s \
  CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"
CMD ["gustguard", "serve", "--host", "0.0.0.0", "--port", "8000", "--viser-port", "8080"]
