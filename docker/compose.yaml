# The service beside PX4 SITL (public image jonasvautherin/px4-gazebo-headless: PX4 + Gazebo, no GUI).
#   docker compose -f docker/compose.yaml up --build
# Then open http://127.0.0.1:8080 ; the API token is printed once in the service's log
# (docker compose -f docker/compose.yaml logs groundstation) and kept in the "data" volume.
# tests/test_docker.py checks that this file agrees with the Dockerfile (config path, data volume, port); the
# PX4 container beside it is not exercised by the tests.
services:
  px4:
    image: jonasvautherin/px4-gazebo-headless:1.14.2
    # args: where to send MAVLink for a GCS (14550) and for the API (14540): the service's address
    command: ["172.28.0.20", "172.28.0.20"]
    networks:
      sitl:
        ipv4_address: 172.28.0.10

  groundstation:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    depends_on: [px4]
    volumes:
      - data:/data
      # the same file the image carries as its default; edit it here and restart, no rebuild needed
      - ./groundstation.toml:/config/groundstation.toml:ro
    ports:
      - "127.0.0.1:8080:8080"
    networks:
      sitl:
        ipv4_address: 172.28.0.20

networks:
  sitl:
    ipam:
      config:
        - subnet: 172.28.0.0/24

volumes:
  data:
