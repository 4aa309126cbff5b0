#!/usr/bin/env bash
# Builds the Python module as a user installs it (docs/PYTHON.md:
# `pip install ./crates/simppm-py`, maturin compiling the extension in
# release against Cargo.lock) into a virtual environment of its own
# (target/python-venv), then runs its pytest suite
# (crates/simppm-py/tests), which compares its images with the command
# line's (target/release/simppm, built when missing).
# Installs what is missing: the build's system packages
# (scripts/ensure-toolchain.sh), Debian's python3-venv, and numpy and pytest
# and mypy from PyPI (maturin comes with pip's isolated build); mypy's
# stubtest checks the type stubs against the module built. Extra arguments
# go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ensure-toolchain.sh
python=${PYTHON:-python3}
target=${CARGO_TARGET_DIR:-target}
venv=$target/python-venv
# Debian's python3 makes virtual environments only with python3-venv.
if ! "$python" -c 'import ensurepip, venv' >/dev/null 2>&1; then
  echo "installing python3-venv..." >&2
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q python3-venv
fi
if ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
  rm -rf "$venv"
  "$python" -m venv "$venv"
fi
py="$venv/bin/python"
"$py" -m pip install -q --disable-pip-version-check numpy pytest mypy
bin=$target/release/simppm
[ -x "$bin" ] || cargo build --release --locked -p simppm
echo "building the module: pip install ./crates/simppm-py" >&2
# --no-deps: numpy is installed above; --force-reinstall: this tree's build
# even where the same version is installed.
MATURIN_PEP517_ARGS="--locked" "$py" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps \
  ./crates/simppm-py
# The wheel carries the type stubs and the marker that they are there.
"$py" - <<'PY'
import importlib.metadata as md
files = {str(f) for f in md.files("simppm")}
missing = {"simppm/__init__.pyi", "simppm/py.typed"} - files
assert not missing, f"the installed simppm lacks {missing}: {sorted(files)}"
PY
echo "stubtest: simppm.pyi against the module" >&2
# (From the target directory: mypy's cache goes there.)
allowlist=$PWD/crates/simppm-py/stubtest-allowlist.txt
(cd "$target" && python-venv/bin/python -m mypy.stubtest simppm --allowlist "$allowlist")
status=0
# No __pycache__ in the source tree.
export PYTHONDONTWRITEBYTECODE=1
SIMPPM_BIN="$(realpath "$bin")" "$py" -m pytest crates/simppm-py/tests -q -p no:cacheprovider "$@" || status=$?
exit "$status"
