# Override for a machine with a Debian mirror but no image registry (scripts/compose-test.sh uses
# it): every image is built from a local Debian base (localhost/debian:bookworm, made with
# debootstrap as scripts/container-test.sh does), PostgreSQL included (postgres/Containerfile,
# Debian's postgresql-15 with the public image's variables). compose.yaml alone keeps the public
# images.
#   podman-compose -f deploy/compose.yaml -f deploy/compose.local.yaml up -d
# Build arguments and limits are listed per service: podman-compose merges a service's mappings
# key by key, so these add to compose.yaml's build sections without repeating them.
services:
  db:
    image: localhost/nbflip-postgres:15
    build:
      context: postgres
      args:
        BASE_IMAGE: ${NBFLIP_BASE_IMAGE:-localhost/debian:bookworm}
    # Explicit limits: runc may not raise the host's defaults inside a container here.
    ulimits: &limits
      nofile: {soft: 1024, hard: 1024}
      nproc: {soft: 1024, hard: 1024}

  node1:
    build: &build
      args:
        BASE_IMAGE: ${NBFLIP_BASE_IMAGE:-localhost/debian:bookworm}
        RUN_TESTS: ${NBFLIP_RUN_TESTS:-1}
    ulimits: *limits

  node2:
    build: *build
    ulimits: *limits
