#!/usr/bin/env bash
# Installs what the tests and builds need when it is missing: rustup targets
# and Debian packages. Safe to run again; does nothing when all is there.
set -euo pipefail

need_targets=(thumbv7em-none-eabihf aarch64-unknown-linux-musl)
installed=$(rustup target list --installed)
for t in "${need_targets[@]}"; do
  if ! grep -qx "$t" <<<"$installed"; then
    echo "setup: adding rustup target $t"
    rustup target add "$t"
  fi
done
# Wanted but not required (DB18/DB19 32-bit builds); the registry may not
# serve it, so a failure only warns.
want_targets=(armv7-unknown-linux-musleabihf)
for t in "${want_targets[@]}"; do
  if ! grep -qx "$t" <<<"$installed"; then
    echo "setup: adding rustup target $t (optional)"
    rustup target add "$t" >/dev/null 2>&1 || echo "setup: warning: rustup target $t unavailable; armv7 builds skipped"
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
# hw: bindgen (v4l camera driver) needs libclang; cross linkers and kernel
# headers for the robot targets; qemu-user runners for the cross binaries.
compgen -G "/usr/lib/llvm-*/lib/libclang.so*" >/dev/null || compgen -G "/usr/lib/*/libclang-[0-9]*.so*" >/dev/null || need_pkgs+=(libclang-dev)
probe aarch64-linux-gnu-gcc gcc-aarch64-linux-gnu
probe /usr/aarch64-linux-gnu/include/linux/videodev2.h linux-libc-dev-arm64-cross
probe /usr/aarch64-linux-gnu/include/sys/time.h libc6-dev-arm64-cross
probe arm-linux-gnueabihf-gcc gcc-arm-linux-gnueabihf
probe /usr/arm-linux-gnueabihf/include/linux/videodev2.h linux-libc-dev-armhf-cross
probe /usr/arm-linux-gnueabihf/include/sys/time.h libc6-dev-armhf-cross
probe qemu-aarch64-static qemu-user-static
probe file file
# host-tools: `dcoach teach` opens an X11 window (minifb loads libX11 and
# libXcursor at run time); its test runs it under Xvfb, types with xdotool
# and takes screenshots with ImageMagick's `import`.
ldconfig -p | grep 'libX11\.so\.6 ' >/dev/null || need_pkgs+=(libx11-6)
ldconfig -p | grep 'libXcursor\.so\.1 ' >/dev/null || need_pkgs+=(libxcursor1)
probe Xvfb xvfb
probe xdotool xdotool
probe import imagemagick

if ((${#need_pkgs[@]})); then
  echo "setup: installing Debian packages: ${need_pkgs[*]}"
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_pkgs[@]}"
fi
