#!/usr/bin/env bash
# Checks the systemd unit with `systemd-analyze verify` (pointed at the built daemon, since
# verify needs the binary to exist): no error and no warning (an unknown key is only a warning,
# so any output fails), and the hardening and restart settings the deployment relies on.
# Usage: bash deploy/check_unit.sh UNIT GROOMLIGHTD
set -euo pipefail
unit=$1 daemon=$2
command -v systemd-analyze >/dev/null || { echo "check_unit: systemd-analyze is not installed (apt-get install systemd)"; exit 1; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
sed "s|/usr/local/bin/groomlightd|$daemon|" "$unit" > "$dir/groomlightd.service"
out=$(cd "$dir" && systemd-analyze verify ./groomlightd.service 2>&1) || { echo "$out"; exit 1; }
if [ -n "$out" ]; then echo "check_unit: systemd-analyze verify warned:"; echo "$out"; exit 1; fi
for key in User=groomlight StateDirectory=groomlight ProtectSystem=strict NoNewPrivileges=true \
           Restart=on-failure RestartPreventExitStatus=2 ExecReload= CapabilityBoundingSet=; do
  grep -q "^$key" "$unit" || { echo "check_unit: $unit has no '$key' line"; exit 1; }
done
echo "check_unit: $unit verified"
