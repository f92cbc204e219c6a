#!/bin/sh
# Test fixture: a Python venv with the lcm package from PyPI (Debian 12's python is externally
# managed, so pip installs only into a venv). Reused when it already imports lcm.
#   setup_pyenv.sh PYTHON VENV_DIR
set -eu
python=$1
venv=$2
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import lcm" 2>/dev/null; then
  echo "setup_pyenv: $venv already has lcm"
  exit 0
fi
"$python" -m venv "$venv" || {
  echo "setup_pyenv: $python -m venv failed (Debian package python3-venv)" >&2
  exit 1
}
"$venv/bin/pip" install --no-input --quiet lcm==1.5.3 || {
  echo "setup_pyenv: pip install lcm failed (needs PyPI)" >&2
  exit 1
}
"$venv/bin/python" -c "import lcm"
echo "setup_pyenv: $venv ready"
