# Sourced by the other scripts: makes sure a C toolchain (the linker Rust
# uses) and a Rust toolchain are installed, installing them when missing.
if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
if ! command -v cc >/dev/null 2>&1; then
  echo "installing a C toolchain (build-essential)..." >&2
  $SUDO apt-get update -q && $SUDO apt-get install -y -q build-essential curl
fi
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "installing Rust with rustup..." >&2
  command -v curl >/dev/null 2>&1 || { $SUDO apt-get update -q && $SUDO apt-get install -y -q curl; }
  curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
  export PATH="$HOME/.cargo/bin:$PATH"
fi
