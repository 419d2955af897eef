#!/usr/bin/env bash
# Checks every unit in systemd/ with `systemd-analyze verify` and fails on any warning (the tool
# itself exits 0 on warnings). The units are staged with scripts/install.sh under a temporary
# DESTDIR, their binaries pointing at this build, so verify can check ExecStart too.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v systemd-analyze >/dev/null || { echo "systemd-analyze not found (Debian: apt-get install systemd)" >&2; exit 1; }
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
DESTDIR="$stage" PREFIX="$PWD/target/release-staged" UNITDIR=/units scripts/install.sh >/dev/null
# The staged units name $PWD/target/release-staged/bin/*: point them at the staged binaries.
sed -i "s|$PWD/target/release-staged/bin/|$stage$PWD/target/release-staged/bin/|g" "$stage"/units/*
out=$(systemd-analyze verify "$stage"/units/*.service "$stage"/units/*.target 2>&1 || true)
if [ -n "$out" ]; then
  echo "$out" >&2
  echo "systemd-analyze verify reported the above" >&2
  exit 1
fi
echo "units verified: $(ls "$stage"/units | tr '\n' ' ')"
