#!/usr/bin/env bash
# Builds target/shaderc/libshaderc_combined.a: Debian's libshaderc_combined.a
# holds shaderc alone and its libshaderc.so is underlinked, so the shaderc
# crate cannot link either as packaged (see docs/ARCHITECTURE.md). Merging it
# with the static glslang and SPIRV-Tools archives gives one archive that
# links into build scripts and binaries alike. .cargo/config.toml points
# SHADERC_LIB_DIR here.
set -euo pipefail
cd "$(dirname "$0")/.."
libdir=/usr/lib/$(gcc -print-multiarch 2>/dev/null || echo x86_64-linux-gnu)
out=target/shaderc
archives=(shaderc_combined glslang MachineIndependent GenericCodeGen OSDependent OGLCompiler SPIRV SPIRV-Tools-opt SPIRV-Tools)
for a in "${archives[@]}"; do
  if [ ! -f "$libdir/lib$a.a" ]; then
    echo "missing $libdir/lib$a.a: install libshaderc-dev glslang-dev spirv-tools" >&2
    exit 1
  fi
done
if [ -f "$out/libshaderc_combined.a" ] && [ "$out/libshaderc_combined.a" -nt "$libdir/libshaderc_combined.a" ]; then
  exit 0
fi
mkdir -p "$out"
{
  echo "CREATE $out/libshaderc_combined.a.tmp"
  for a in "${archives[@]}"; do echo "ADDLIB $libdir/lib$a.a"; done
  echo "SAVE"
  echo "END"
} | ar -M
mv "$out/libshaderc_combined.a.tmp" "$out/libshaderc_combined.a"
echo "built $out/libshaderc_combined.a" >&2
