#!/usr/bin/env bash
# Run the core, operator and harness tests inside Debian 13's own Blender binary (4.3.2, Python
# 3.13, numpy 2.2), with OctaWave installed from the built cp313 zip by Blender's extension tool, then
# the checks that need a real window (modal operators, Esc, undo, the drawn panel) in the same
# Blender under Xvfb with software OpenGL. The Debian root is made with debootstrap when missing
# (about 1.7 GB, a minute or two; the downloaded packages are deleted once installed).
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
root="${OCTAWAVE_DEBIAN_ROOT:-/var/cache/octawave/debian13}"
data="${OCTAWAVE_DATA:-$(dirname "$repo")/shared/data}"
python="${PYTHON:-$repo/.venv/bin/python}"

if [ ! -x "$root/usr/bin/blender" ]; then
  command -v debootstrap >/dev/null || { apt-get update -qq && apt-get install -y -qq debootstrap >/dev/null; }
  mkdir -p "$root"
  debootstrap --variant=minbase trixie "$root" http://deb.debian.org/debian >/dev/null
  mountpoint -q "$root/proc" || mount -t proc proc "$root/proc"
  chroot "$root" /bin/bash -c "export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && \
    apt-get install -y -qq --no-install-recommends blender python3-numpy python3-pytest \
      xvfb xauth libgl1-mesa-dri >/dev/null && apt-get clean"
fi
if [ ! -x "$root/usr/bin/xvfb-run" ]; then  # roots made before the window checks existed
  mountpoint -q "$root/proc" || mount -t proc proc "$root/proc"
  chroot "$root" /bin/bash -c "export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && \
    apt-get install -y -qq --no-install-recommends xvfb xauth libgl1-mesa-dri >/dev/null && apt-get clean"
fi
mountpoint -q "$root/proc" || mount -t proc proc "$root/proc"
ln -sf /proc/self/mounts "$root/etc/mtab"  # Blender lists mounted file systems at start-up

"$python" "$repo/tools/build_extension.py" --platforms linux-x64 --pythons 3.13 --out "$repo/build/dist313" >/dev/null
zip_file="$(ls "$repo"/build/dist313/octawave-*-linux_x64.zip)"

work="$root/work"
rm -rf "$work" && mkdir -p "$work/octawave" "$work/shared"
cp -a "$repo/addon" "$repo/headless" "$repo/tests" "$repo/assets" "$repo/docs" "$repo/README.md" "$repo/pyproject.toml" \
  "$work/octawave/"
cp -a "$data" "$work/shared/data"
cp "$zip_file" "$work/"

chroot "$root" /bin/bash -c "
  set -e
  export HOME=/tmp/octawave-home OCTAWAVE_DATA=/work/shared/data
  rm -rf \$HOME && mkdir -p \$HOME
  blender --version | head -1
  blender --command extension install-file -r user_default -e /work/$(basename "$zip_file") 2>/dev/null | tail -1
  cd /work/octawave
  # Two Blender processes at once (the machine's two cores), three to four minutes each: the
  # harness's subprocess tests with the core tests (another numpy than the venvs' 1.26), and
  # the operator tests with the rest of the harness and the parameterization's core tests
  # (stop 51: 270 s and 184 s with those in the first). Each has its own pytest temporary root;
  # their logs are printed in turn.
  run_tests() {
    name=\$1; shift
    blender -b --python-exit-code 1 --python tests/run_in_blender.py -- -q -p no:cacheprovider \
      --basetemp=/tmp/octawave-pytest-\$name \"\$@\" >/tmp/octawave-\$name.log 2>&1
  }
  run_tests cli tests/harness/test_cli.py tests/core --ignore=tests/core/test_parameterize.py & cli=\$!
  run_tests operators tests/blender tests/harness tests/core/test_parameterize.py \
    --ignore=tests/harness/test_cli.py & operators=\$!
  status=0
  wait \$cli || status=1
  wait \$operators || status=1
  cat /tmp/octawave-operators.log /tmp/octawave-cli.log
  [ \$status -eq 0 ]
  xvfb-run -a -s '-screen 0 1280x800x24' blender --enable-event-simulate --python-exit-code 1 \
    --python tests/ui/run_ui_checks.py 2>&1 | grep -E '^(PASS|FAIL|UI checks|Traceback|  File|[A-Za-z]*Error)'
  exit \${PIPESTATUS[0]}
"
