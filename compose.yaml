# A zenoh router, Redis (the shared store) and two planner replicas (docs/deploy.md).
#
#   docker compose up --build -d
#   curl -s http://127.0.0.1:8001/readyz
#
# Robots connect to the router, tcp/<this host>:7447, and query cpgm/plan; the
# router sends each query to one planner replica that is up. HTTP clients use
# the replicas directly (127.0.0.1:8001 and :8002) or a load balancer in front
# of them. The planners share maps and named maps through Redis (CPGM_STORE_URL):
# a map uploaded to one is planned by map_id on the other, and an update of a
# named map on one is followed by the other. Redis is not published on the host.
# Every port is bound to 127.0.0.1: set CPGM_BIND to a host address
# (or 0.0.0.0) to publish them, and then set an API key and zenoh TLS / access
# control as docs/deploy.md describes.
name: cpgm

x-planner: &planner
  image: ${CPGM_IMAGE:-localhost/cpgm:latest}
  build:
    context: .
  init: true
  restart: unless-stopped
  depends_on:
    - zenoh-router
    - redis
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  stop_grace_period: 20s
  # The image's HEALTHCHECK polls /readyz.
  environment:
    # Planners are zenoh clients of the router: it routes robots' queries to
    # them and notices when one goes away.
    CPGM_ZENOH_MODE: client
    CPGM_ZENOH_CONNECT: '["tcp/zenoh-router:7447"]'
    CPGM_ZENOH_LISTEN: "[]"
    CPGM_LOG_LEVEL: ${CPGM_LOG_LEVEL:-info}
    # The shared store. A planner that starts before Redis, or loses it, keeps
    # planning on the maps it holds and answers uploads and updates with 503
    # STORE_UNAVAILABLE until Redis answers again.
    CPGM_STORE_URL: redis://redis:6379/0
    # With requirepass set on Redis (below), the same password here; empty
    # means "take it from the shell running compose, if it is set there".
    CPGM_STORE_PASSWORD:
    # With a key set, HTTP clients must send it as the X-API-Key header.
    # Empty here means "take CPGM_API_KEY from the shell running compose, if
    # it is set there" (export CPGM_API_KEY=$(openssl rand -hex 32)).
    CPGM_API_KEY:
    # A whole zenoh config file instead (TLS, access control); it overrides
    # CPGM_ZENOH_MODE/CONNECT/LISTEN. Uncomment with the volume below.
    # CPGM_ZENOH_CONFIG: /etc/cpgm/zenoh.json5
  # volumes:
  #   - ./deploy/planner.json5:/etc/cpgm/zenoh.json5:ro
  #   - ./deploy/tls:/etc/cpgm/tls:ro

services:
  zenoh-router:
    # Same 1.x release as the eclipse-zenoh Python package the planners use.
    image: docker.io/eclipse/zenoh:1.10.2
    init: true
    restart: unless-stopped
    # Default router config: listens on tcp/[::]:7447. Multicast scouting is
    # pointless on a compose network; robots connect to the router explicitly.
    command: ["--no-multicast-scouting"]
    # A config file instead (TLS, access control; docs/deploy.md):
    # command: ["--config", "/etc/zenoh/router.json5"]
    # volumes:
    #   - ./deploy/router.json5:/etc/zenoh/router.json5:ro
    #   - ./deploy/tls:/etc/zenoh/tls:ro
    environment:
      RUST_LOG: ${ZENOH_LOG:-info}
    ports:
      - "${CPGM_BIND:-127.0.0.1}:7447:7447/tcp"

  redis:
    image: docker.io/library/redis:7.2.7
    init: true
    restart: unless-stopped
    # Append-only file on, fsynced before every write is answered: a version
    # the service acknowledged survives a crash of Redis or of its host. No RDB
    # snapshots: the AOF (rewritten by Redis as it grows) is the one copy.
    # For a password add: "--requirepass", "${CPGM_STORE_PASSWORD}"
    command:
      - redis-server
      - --appendonly
      - "yes"
      - --appendfsync
      - always
      - --save
      - ""
      - --dir
      - /data
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 2s
      retries: 5
    # The image's redis user (its /data, and so the new volume, is theirs):
    # the entrypoint then needs no capability to change users.
    user: "999:999"
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    stop_grace_period: 20s

  planner-1:
    <<: *planner
    ports:
      - "${CPGM_BIND:-127.0.0.1}:8001:8000"

  planner-2:
    <<: *planner
    ports:
      - "${CPGM_BIND:-127.0.0.1}:8002:8000"

volumes:
  redis-data:
