# One host: the API, one learner and workers in containers of the one image (deploy/Dockerfile),
# meeting over Cyclone DDS with the same unicast configuration as on Kubernetes; the peers are the
# compose services' names.
#   docker build -f deploy/Dockerfile -t activesense:latest .
#   docker compose -f deploy/compose.yaml up -d --scale worker=4
#   activesense submit config.json --api http://127.0.0.1:8080 --wait
name: activesense
x-dds: &dds
  ACTIVESENSE_DDS_PEER_API: api
  ACTIVESENSE_DDS_PEER_LEARNER0: learner
services:
  api:
    image: activesense:latest
    restart: unless-stopped
    command:
      - activesense-api
      - --listen
      - 0.0.0.0:8080
      - --db
      - /var/lib/activesense/results.sqlite
      - --domain
      - "0"
      - --dds-config
      - /etc/activesense/cyclonedds/unicast.xml
    environment: *dds
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - api-db:/var/lib/activesense
    stop_grace_period: 30s
    healthcheck:
      # The image has no HTTP client; the CLI asks the API (exit 0 only on an answer).
      test: [CMD, activesense, list, --api, "http://127.0.0.1:8080", --max-results, "1"]
      interval: 10s
      retries: 3
  learner:
    image: activesense:latest
    restart: unless-stopped
    command:
      - activesense-learner
      - --id
      - learner0
      - --state-dir
      - /var/lib/activesense-learner
      - --domain
      - "0"
      - --dds-config
      - /etc/activesense/cyclonedds/unicast.xml
    environment: *dds
    volumes:
      - learner-state:/var/lib/activesense-learner
    stop_grace_period: 60s
  worker:
    image: activesense:latest
    restart: unless-stopped
    command:
      - activesense-worker
      - --domain
      - "0"
      - --dds-config
      - /etc/activesense/cyclonedds/unicast.xml
    environment: *dds
    stop_grace_period: 30s
    deploy:
      resources:
        limits:
          cpus: "1"
volumes:
  api-db:
  learner-state:
