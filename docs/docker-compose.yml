# MagHand with PostgreSQL: from the repository root,
#   MAGHAND_ADMIN_PASSWORD=choose-one docker compose -f docs/docker-compose.yml up --build
# then open http://localhost:8000/ and log in as admin. Data lives in two named volumes.
services:
  db:
    image: postgres:16
    environment:
      POSTGRES_USER: maghand
      POSTGRES_PASSWORD: maghand
      POSTGRES_DB: maghand
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U maghand -d maghand"]
      interval: 5s
      timeout: 5s
      retries: 10

  maghand:
    build:
      context: ..
      dockerfile: Dockerfile
    depends_on:
      db:
        condition: service_healthy
    environment:
      MAGHAND_DATABASE_URL: postgresql+psycopg://maghand:maghand@db:5432/maghand
      MAGHAND_ADMIN_USER: admin
      MAGHAND_ADMIN_PASSWORD: ${MAGHAND_ADMIN_PASSWORD:?set MAGHAND_ADMIN_PASSWORD}
      # tokens survive restarts and replicas when the key is fixed; else one is kept in /data
      MAGHAND_SECRET_KEY: ${MAGHAND_SECRET_KEY:-}
      MAGHAND_DEVICE: sim
    ports:
      - "8000:8000"
    volumes:
      - maghand-data:/data

volumes:
  pgdata:
  maghand-data:
