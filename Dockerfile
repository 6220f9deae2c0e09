# uniplan service: docker build -t uniplan . && docker run -p 8000:8000 uniplan
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    UNIPLAN_HOST=0.0.0.0 \
    UNIPLAN_PORT=8000 \
    UNIPLAN_WORKERS=2

RUN useradd --create-home --uid 10001 uniplan
WORKDIR /app

# The library and the service with its runtime dependencies only (the service extra); the
# tools (uniplan/) and the test extra stay out of the image.
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY api ./api
RUN python -m venv /opt/venv && /opt/venv/bin/pip install '.[service]'
ENV PATH=/opt/venv/bin:$PATH

USER uniplan
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=3s --start-period=60s --retries=3 \
    CMD python -c "import urllib.request, os; urllib.request.urlopen(f'http://127.0.0.1:{os.environ.get(\"UNIPLAN_PORT\", \"8000\")}/healthz', timeout=2)"
# Solver processes come from UNIPLAN_WORKERS; one uvicorn process fronts them.
CMD ["python", "-m", "api"]
