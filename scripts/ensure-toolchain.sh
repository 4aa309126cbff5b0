# Sourced by the other scripts: makes sure the build's system dependencies
# are installed, installing what is missing (Debian/Ubuntu, apt-get):
# - a C toolchain (the linker Rust uses) and Rust itself (rustup);
# - the Vulkan loader, Mesa's lavapipe driver, the validation layers, and
#   shaderc/glslang/SPIRV-Tools, whose static archives the shaderc crate
#   links (crates/simppm-shaderc adds the ones Debian's libshaderc lacks).
if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
apt_packages=(build-essential curl mesa-vulkan-drivers libvulkan-dev libshaderc-dev glslang-dev
  glslang-tools spirv-tools vulkan-validationlayers vulkan-tools)
missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "installing ${missing[*]}..." >&2
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q "${missing[@]}"
fi
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "installing Rust with rustup..." >&2
  curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
  export PATH="$HOME/.cargo/bin:$PATH"
fi
