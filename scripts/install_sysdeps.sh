#!/usr/bin/env bash
# Install the Debian tools some tests need: check_urdf (liburdfdom-tools) and
# headless Chromium.  Only when running as root and the tools are missing; never fatal
# outside CI (the tests then skip), fatal in CI (CI=true) so a missing tool is seen.
set -u
need=()
command -v check_urdf >/dev/null 2>&1 || need+=(liburdfdom-tools)
command -v chromium >/dev/null 2>&1 || need+=(chromium)
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" != "0" ]; then
  echo "install_sysdeps: not root; missing ${need[*]} (tests that need them will skip)" >&2
  exit 0
fi
echo "install_sysdeps: installing ${need[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq "${need[@]}" >/dev/null; }; then
  echo "install_sysdeps: apt-get failed" >&2
  [ "${CI:-}" = "true" ] && exit 1
fi
exit 0
