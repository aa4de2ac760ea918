# SIAT landscapes behind nginx: N api replicas sharing one Redis render cache, the landscapes
# users POST stored durably in PostgreSQL.
#   docker compose -f docker/compose.yaml up -d --build        # 2 replicas, on http://localhost:8080
#   SIAT_REPLICAS=4 docker compose -f docker/compose.yaml up -d  # or: up -d --scale api=4
#   docker compose -f docker/compose.yaml run --rm warm          # pre-render the standard views
# NVIDIA GPU: add -f docker/compose.gpu.yaml. Settings: README.md, "Operations".
name: siat

x-siat-env: &siat-env
  SIAT_REDIS_URL: redis://redis:6379/0
  SIAT_CACHE_DIR: /var/cache/siat
  SIAT_CACHE_MEMORY_MB: ${SIAT_CACHE_MEMORY_MB:-256}
  SIAT_CACHE_DISK_MB: ${SIAT_CACHE_DISK_MB:-2048}
  SIAT_RENDER_TIMEOUT_S: ${SIAT_RENDER_TIMEOUT_S:-30}
  SIAT_MAX_N: ${SIAT_MAX_N:-10}
  SIAT_MAX_SIZE: ${SIAT_MAX_SIZE:-4096}
  SIAT_LOG_JSON: "true"
  SIAT_LOG_LEVEL: ${SIAT_LOG_LEVEL:-info}
  SIAT_REDIS_TTL_S: ${SIAT_REDIS_TTL_S:-}
  SIAT_LANDSCAPES_MEMORY_MB: ${SIAT_LANDSCAPES_MEMORY_MB:-256}
  SIAT_MAX_BODY_BYTES: ${SIAT_MAX_BODY_BYTES:-1048576}
  SIAT_SOAP_MAX_BODY_BYTES: ${SIAT_SOAP_MAX_BODY_BYTES:-2097152}
  # true for the SIAT Flex client in a browser: Flash Player hands Flex no body of a 4xx/5xx
  SIAT_SOAP_FAULTS_HTTP_200: ${SIAT_SOAP_FAULTS_HTTP_200:-false}
  SIAT_GZIP: "false"  # nginx compresses (docker/nginx.conf)

services:
  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: siat-landscapes:latest
    command: ["serve"]
    environment:
      <<: *siat-env
      SIAT_HOST: 0.0.0.0
      SIAT_PORT: "8000"
      SIAT_WORKERS: ${SIAT_WORKERS:-2}
      # the address SOAP clients find in the WSDL: nginx's, as the users reach it
      SIAT_PUBLIC_URL: ${SIAT_PUBLIC_URL:-http://localhost:8080}
      # the durable spec store (engine/specstore.py): every id handed out resolves for good
      SIAT_SPEC_DB_URL: postgresql://siat:${SIAT_POSTGRES_PASSWORD:-siat}@postgres:5432/siat
    volumes:
      - siat-cache:/var/cache/siat  # one disk cache shared by the replicas on this host
    deploy:
      replicas: ${SIAT_REPLICAS:-2}
    healthcheck:
      test: ["CMD", "siat-entrypoint", "healthcheck"]
      interval: 15s
      timeout: 5s
      start_period: 60s
      retries: 3
    depends_on:
      redis:
        condition: service_healthy
      postgres:
        condition: service_healthy
    init: true
    stop_grace_period: 40s  # siat serve lets in-flight requests finish for up to 30 s
    restart: unless-stopped

  warm:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: siat-landscapes:latest
    profiles: ["warm"]  # a one-off job: docker compose run --rm warm
    command: ["warm", "--processes", "2"]
    environment:
      <<: *siat-env
    volumes:
      - siat-cache:/var/cache/siat
    depends_on:
      redis:
        condition: service_healthy
    init: true
    restart: "no"

  redis:
    image: redis:7-alpine
    # a cache, not a database: no persistence, least recently used out at the memory bound
    command: ["redis-server", "--save", "", "--appendonly", "no",
              "--maxmemory", "${SIAT_REDIS_MAXMEMORY:-1gb}", "--maxmemory-policy", "allkeys-lru"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 5
    restart: unless-stopped

  postgres:
    image: postgres:16-alpine
    # a database, not a cache: the specs users POST, on a volume of their own; reached by the
    # api replicas only (no port published). Set SIAT_POSTGRES_PASSWORD before the first up.
    environment:
      POSTGRES_USER: siat
      POSTGRES_DB: siat
      POSTGRES_PASSWORD: ${SIAT_POSTGRES_PASSWORD:-siat}
    volumes:
      - siat-specs:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "siat", "-d", "siat"]
      interval: 5s
      timeout: 3s
      retries: 10
    stop_grace_period: 60s  # a clean shutdown writes its checkpoint
    restart: unless-stopped

  nginx:
    image: nginx:1.28-alpine
    ports:
      - "${SIAT_HTTP_PORT:-8080}:80"
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1/nginx-health"]
      interval: 15s
      timeout: 5s
      retries: 3
    depends_on:
      api:
        condition: service_healthy
    restart: unless-stopped

volumes:
  siat-cache:
  siat-specs:
