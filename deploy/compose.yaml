# A small nbflipd farm: PostgreSQL, two daemons on it, one data volume they share (outputs,
# checkpoints and meshes must be visible to every node: docs/ARCHITECTURE.md section 10).
#
#   export NBFLIP_TOKEN=$(openssl rand -hex 24) NBFLIP_DB_PASSWORD=$(openssl rand -hex 24)
#   docker compose -f deploy/compose.yaml up -d --build      (or: podman compose, podman >= 4.7)
#   podman-compose -p nbflip -f deploy/compose.yaml up -d --build     (Debian 12's podman-compose)
#   curl -H "Authorization: Bearer $NBFLIP_TOKEN" http://127.0.0.1:8081/v1/jobs
#
# Either node answers for every job (8081 and 8082); kill one and its running job moves to the
# other within about 11 s and resumes from its checkpoint.
# Without an image registry add -f deploy/compose.local.yaml (README, "Many daemons, one queue";
# scripts/compose-test.sh runs and checks it that way).
name: nbflip

x-node: &node
  build:
    context: ..
    dockerfile: Dockerfile
  image: localhost/nbflip:latest
  depends_on:
    db:
      condition: service_healthy
  environment:
    # The password comes from PGPASSWORD (libpq reads it), not from the URL.
    NBFLIP_STORE: postgresql://nbflip@db:5432/nbflip
    PGPASSWORD: ${NBFLIP_DB_PASSWORD:?set NBFLIP_DB_PASSWORD}
    # Quoted: the message holds ": ", which YAML would take for a nested mapping.
    NBFLIP_TOKEN: "${NBFLIP_TOKEN:?set NBFLIP_TOKEN: the daemons listen beyond loopback}"
  volumes:
    - data:/data
  restart: unless-stopped
  # SIGTERM lets running jobs checkpoint and go back to the queue.
  stop_grace_period: 60s

services:
  db:
    image: docker.io/library/postgres:15-bookworm
    environment:
      POSTGRES_USER: nbflip
      POSTGRES_DB: nbflip
      POSTGRES_PASSWORD: ${NBFLIP_DB_PASSWORD:?set NBFLIP_DB_PASSWORD}
    volumes:
      - db:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "nbflip", "-d", "nbflip"]
      interval: 5s
      timeout: 3s
      retries: 20

  node1:
    <<: *node
    command: ["--node-name", "node1"]
    ports:
      - "127.0.0.1:8081:8080"

  node2:
    <<: *node
    command: ["--node-name", "node2"]
    ports:
      - "127.0.0.1:8082:8080"

volumes:
  db:
  data:
