#!/usr/bin/env bash
# Installs (or, with --uninstall, removes) the SABiR services on this machine:
#   binaries  -> $PREFIX/bin            (default /usr/local/bin)
#   config    -> $ETC/sabir.toml        (default /etc/sabir; an existing file is kept)
#   key       -> $ETC/monitor.key       (the monitor's signing secret, mode 0600, owner sabir;
#                                        made once, an existing key is kept)
#   units     -> $UNITDIR               (default /etc/systemd/system)
#   state     -> $STATE                 (default /var/lib/sabir: model file, incident files)
#   user/group sabir (system account; created if missing, kept on uninstall)
#   group sabir-operators (may command the delegator; created if missing, kept on uninstall)
# DESTDIR stages everything under another root (packaging, tests): no user is created then
# and systemd is not told.
#
#   sudo scripts/install.sh                 # build, install, enable sabir.target
#   sudo scripts/install.sh --uninstall     # stop, disable, remove binaries and units
set -euo pipefail
cd "$(dirname "$0")/.."

PREFIX="${PREFIX:-/usr/local}"
ETC="${ETC:-/etc/sabir}"
UNITDIR="${UNITDIR:-/etc/systemd/system}"
STATE="${STATE:-/var/lib/sabir}"
DESTDIR="${DESTDIR:-}"
bins=(sim-plant controller monitor models sabir-bridge)
units=(sabir-plant.service sabir-controller.service sabir-monitor.service sabir-bridge.service sabir.target)
# Installed, never enabled here: it belongs on the lab's router host (docs/deployment.md).
router_unit=sabir-zenoh-router.service

live() { [ -z "$DESTDIR" ] && command -v systemctl >/dev/null && [ -d /run/systemd/system ]; }

if [ "${1:-}" = "--uninstall" ]; then
  if live; then systemctl disable --now sabir.target "${units[@]}" "$router_unit" 2>/dev/null || true; fi
  for b in "${bins[@]}"; do rm -f "$DESTDIR$PREFIX/bin/$b"; done
  for u in "${units[@]}" "$router_unit"; do rm -f "$DESTDIR$UNITDIR/$u"; done
  if live; then systemctl daemon-reload; fi
  echo "removed binaries and units; kept $ETC, $STATE and the sabir user"
  exit 0
fi

cargo build --release --workspace --bins
install -d "$DESTDIR$PREFIX/bin" "$DESTDIR$ETC" "$DESTDIR$UNITDIR" "$DESTDIR$STATE/incidents"
for b in "${bins[@]}"; do install -m 0755 "target/release/$b" "$DESTDIR$PREFIX/bin/$b"; done
if [ ! -f "$DESTDIR$ETC/sabir.toml" ]; then
  # The services' settings: the key, iceoryx2's files and the operator socket under the units'
  # runtime directory /run/sabir, commands for the sabir-operators group.
  sed -e "s|^key-file = \"\"|key-file = \"$ETC/monitor.key\"|" \
    -e "s|^root-path = \"\"|root-path = \"/run/sabir/iceoryx2\"|" \
    -e "s|^operator-socket = \"\"|operator-socket = \"/run/sabir/control.sock\"|" \
    -e "s|^operator-group = \"\"|operator-group = \"sabir-operators\"|" \
    config/sabir.toml > "$DESTDIR$ETC/sabir.toml"
  chmod 0644 "$DESTDIR$ETC/sabir.toml"
fi
if [ ! -f "$DESTDIR$ETC/monitor.key" ]; then
  "$DESTDIR$PREFIX/bin/monitor" keygen --out "$DESTDIR$ETC/monitor.key" >/dev/null
fi
for u in "${units[@]}" "$router_unit"; do
  sed -e "s|/usr/local/bin/|$PREFIX/bin/|g" -e "s|/etc/sabir/|$ETC/|g" -e "s|/var/lib/sabir|$STATE|g" \
    "systemd/$u" > "$DESTDIR$UNITDIR/$u"
  chmod 0644 "$DESTDIR$UNITDIR/$u"
done
if [ -z "$DESTDIR" ]; then
  getent group sabir >/dev/null || groupadd --system sabir
  getent passwd sabir >/dev/null || useradd --system --gid sabir --home-dir "$STATE" --shell /usr/sbin/nologin sabir
  # Operators: members may command the delegator (`usermod -aG sabir-operators NAME`); every other
  # local user may read its status.
  getent group sabir-operators >/dev/null || groupadd --system sabir-operators
  chown -R sabir:sabir "$STATE"
  chown sabir:sabir "$ETC/monitor.key" && chmod 0600 "$ETC/monitor.key"
fi
if [ ! -f "$DESTDIR$STATE/hs.dbn" ]; then
  echo "no model at $STATE/hs.dbn: train one, e.g."
  echo "  $PREFIX/bin/models train --simulate 400 --held-out 400 --beta 0.0005 --model hs --out $STATE/hs.dbn"
fi
if live; then
  systemctl daemon-reload
  systemctl enable sabir.target "${units[@]}"
  echo "installed; start with: systemctl start sabir.target"
  echo "on the lab's Zenoh router host: systemctl enable --now $router_unit"
else
  echo "installed under ${DESTDIR:-/} (systemd not told)"
fi
