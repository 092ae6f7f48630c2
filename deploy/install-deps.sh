#!/usr/bin/env bash
# Installs every build and test dependency of CEP from Debian 12 packages.
# Idempotent: packages already present are left alone. Must run as root (or via sudo).
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config ninja-build
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libeigen3-dev libsvm-dev libsqlite3-dev sqlite3 libspdlog-dev libfmt-dev
  libmujoco-dev libqhull-dev
  nlohmann-json3-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev libcpp-httplib-dev
  libssl-dev zlib1g-dev openssl
  python3 python3-numpy
  # client/python/cep_stream.py and its test (Debian's /usr/bin/python3 with gRPC)
  python3-grpcio python3-protobuf
  # promtool checks /metrics in tests/server (Debian ships it in prometheus)
  prometheus
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "cep: all dependencies already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "cep: installing ${#missing[@]} Debian packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
