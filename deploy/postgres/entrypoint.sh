#!/bin/sh
# First start: create the cluster with POSTGRES_USER as its superuser (password
# POSTGRES_PASSWORD, required over TCP) and the database POSTGRES_DB, as the public postgres image
# does. Every start: run the server in the foreground, listening on all addresses.
set -eu
: "${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}"
user="${POSTGRES_USER:-postgres}"
db="${POSTGRES_DB:-$user}"
if [ ! -s "$PGDATA/PG_VERSION" ]; then
  pwfile=$(mktemp)
  printf '%s\n' "$POSTGRES_PASSWORD" >"$pwfile"
  initdb -D "$PGDATA" -U "$user" --pwfile="$pwfile" --auth-local=trust \
    --auth-host=scram-sha-256 --encoding=UTF8 >/dev/null
  rm -f "$pwfile"
  # initdb's pg_hba.conf admits TCP from loopback only; the daemons come from other containers.
  echo "host all all all scram-sha-256" >>"$PGDATA/pg_hba.conf"
  if [ "$db" != postgres ]; then
    # A socket-only server for the one statement, so nothing can connect half-way.
    pg_ctl -D "$PGDATA" -o "-c listen_addresses=''" -w start >/dev/null
    createdb -U "$user" "$db"
    pg_ctl -D "$PGDATA" -m fast -w stop >/dev/null
  fi
  echo "nbflip-postgres: created the cluster, user $user, database $db"
fi
exec postgres -D "$PGDATA" -c listen_addresses='*'
