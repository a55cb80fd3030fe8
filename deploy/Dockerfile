# syntax=docker/dockerfile:1
# One image for every activesense service; the command chooses which (activesense-api,
# activesense-learner, activesense-worker, activesense). Built from the repository's root:
#   docker build -f deploy/Dockerfile -t activesense:latest .
# The build stage installs what the build needs with the project's own scripts/setup (--build:
# no test tools, browser or benchmark peers) and builds the four binaries; the runtime stage holds only them, their shared libraries, the dashboard's
# files and the chart library the API serves, and runs as an unprivileged user.

FROM debian:12 AS build
WORKDIR /src
COPY scripts/setup scripts/setup
RUN bash scripts/setup --build && rm -rf /var/lib/apt/lists/*
COPY CMakeLists.txt ./
COPY cmake cmake
COPY proto proto
COPY common common
COPY services services
COPY deploy/container deploy/container
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DACTIVESENSE_BUILD_TESTS=OFF -DACTIVESENSE_BUILD_BENCH=OFF \
 && cmake --build /build \
      --target activesense-api activesense-learner activesense-worker activesense \
 && cmake --install /build --prefix /out --component api \
 && bash deploy/container/collect-runtime /out \
      /build/services/api/activesense-api /build/services/learner/activesense-learner \
      /build/services/worker/activesense-worker /build/services/cli/activesense \
 && mkdir -p /out/chart.js && cp -L /usr/share/javascript/chart.js/chart.min.js /out/chart.js/

FROM debian:12-slim AS runtime
COPY --from=build /out/bin /opt/activesense/bin
COPY --from=build /out/lib /opt/activesense/lib
COPY --from=build /out/share /opt/activesense/share
COPY --from=build /out/chart.js/chart.min.js /usr/share/javascript/chart.js/chart.min.js
COPY deploy/cyclonedds/unicast.xml /etc/activesense/cyclonedds/unicast.xml
RUN echo /opt/activesense/lib > /etc/ld.so.conf.d/activesense.conf && ldconfig \
 && groupadd --system --gid 10001 activesense \
 && useradd --system --uid 10001 --gid 10001 --home-dir /var/lib/activesense --no-create-home \
      --shell /usr/sbin/nologin activesense \
 && install -d -o 10001 -g 10001 /var/lib/activesense /var/lib/activesense-learner
ENV PATH=/opt/activesense/bin:$PATH
USER 10001:10001
WORKDIR /var/lib/activesense
# activesense-api --listen 0.0.0.0:8080; DDS on domain D uses UDP 7400 + 250 D + 10 and up.
EXPOSE 8080
CMD ["activesense-api", "--help"]
