# MagHand server image: `docker build -t maghand .`, then
#   docker run -p 8000:8000 -v maghand-data:/data maghand
# (README, "Container"; docs/docker-compose.yml runs it with PostgreSQL).

# ---- builder: compile the estimator's Cython extensions into a wheel, with every dependency
FROM python:3.11-slim AS builder
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY pyproject.toml setup.py README.md ./
COPY estimator ./estimator
COPY server ./server
RUN pip wheel --no-cache-dir --wheel-dir /wheels '.[postgres]'

# ---- runtime: the installed `maghand` command, no compiler, not root
FROM python:3.11-slim
RUN useradd --system --create-home --uid 10001 maghand \
    && mkdir -p /data \
    && chown maghand:maghand /data
COPY --from=builder /wheels /wheels
RUN pip install --no-cache-dir --no-index --find-links=/wheels 'maghand[postgres]' \
    && rm -rf /wheels
COPY web /opt/maghand/web
ENV MAGHAND_DATA_DIR=/data \
    MAGHAND_WEB_DIR=/opt/maghand/web \
    MAGHAND_HOST=0.0.0.0 \
    MAGHAND_PORT=8000 \
    PYTHONUNBUFFERED=1
VOLUME ["/data"]
EXPOSE 8000
USER maghand
WORKDIR /home/maghand
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import os, sys, urllib.request; port = os.environ.get('MAGHAND_PORT', '8000'); sys.exit(0 if urllib.request.urlopen(f'http://127.0.0.1:{port}/api/health', timeout=4).status == 200 else 1)"]
ENTRYPOINT ["maghand"]
CMD ["serve", "--host", "0.0.0.0"]
