#!/usr/bin/env bash
# Installs what the tests and builds need when it is missing: rustup targets
# and Debian packages. Safe to run again; does nothing when all is there.
set -euo pipefail

need_targets=(thumbv7em-none-eabihf)
installed=$(rustup target list --installed)
for t in "${need_targets[@]}"; do
  if ! grep -qx "$t" <<<"$installed"; then
    echo "setup: adding rustup target $t"
    rustup target add "$t"
  fi
done

# Debian packages: "command-or-file package" pairs; a package is installed
# when its probe is missing.
need_pkgs=()
probe() { # probe PATH_OR_COMMAND PACKAGE
  if [[ "$1" == /* ]]; then [[ -e "$1" ]] || need_pkgs+=("$2")
  else command -v "$1" >/dev/null 2>&1 || need_pkgs+=("$2"); fi
}
# (entries are added here as features need them)

if ((${#need_pkgs[@]})); then
  echo "setup: installing Debian packages: ${need_pkgs[*]}"
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_pkgs[@]}"
fi
