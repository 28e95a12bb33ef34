# nbflipd in a container. Stage 1 builds and tests with the same set-up script as the README;
# stage 2 carries only what `cmake --install` installs (nbflip, nbflipd, the shipped data) and
# their runtime libraries.
#   podman build -t nbflip .            (or docker build; see scripts/container-test.sh)
#   podman run -e NBFLIP_TOKEN=... -p 127.0.0.1:8080:8080 -v nbflip-data:/data nbflip
# The daemon listens on 0.0.0.0 inside the container, which is beyond loopback: it refuses to
# start without a token (NBFLIP_TOKEN, or `--token-file FILE` after the image name) unless
# `--allow-unauthenticated` is passed the same way, and then it logs a warning (README,
# "Container"). Publishing the port only to the host's loopback does not make an open daemon
# safe: every local user and every other container on the network could reach it.
ARG BASE_IMAGE=debian:bookworm-slim

FROM ${BASE_IMAGE} AS build
ARG JOBS=2
ARG RUN_TESTS=1
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
COPY scripts/setup.sh scripts/setup.sh
RUN scripts/setup.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DNBFLIP_BUILD_BENCHMARKS=OFF \
 && cmake --build build -j "${JOBS}" \
 && if [ "${RUN_TESTS}" = 1 ]; then ctest --test-dir build --output-on-failure -j "${JOBS}"; fi \
 && cmake --install build --prefix /opt/nbflip --strip

FROM ${BASE_IMAGE} AS runtime
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends \
      libopenvdb10.0 libtbb12 libhdf5-103-1 libhdf5-cpp-103-1 libsqlite3-0 libpng16-16 \
      libssl3 libassimp5 libboost-iostreams1.74.0 libpq5 curl \
      libplplot17 plplot-driver-cairo \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin nbflip \
 && mkdir -p /data && chown nbflip:nbflip /data
# What `cmake --install` put under the prefix: bin/nbflip, bin/nbflipd, share/nbflip/ (the
# binaries find the data relative to themselves).
COPY --from=build /opt/nbflip /usr/local
USER nbflip
VOLUME /data
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/usr/local/bin/nbflipd", "--listen", "0.0.0.0:8080", "--data-dir", "/data"]
