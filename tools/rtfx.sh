#!/usr/bin/env bash
# Sets up a virtual environment with pinned bpy and numpy, then runs a job in it.
#
#   bash tools/rtfx.sh demo [--blender 5.0] [args for "python -m addon demo"]
#   bash tools/rtfx.sh test [--blender 5.0] [args for pytest]
#   bash tools/rtfx.sh shell [--blender 5.0] -- CMD ...   (run CMD inside the environment)
#
# Environments live in .venv/blender-<version>, downloaded wheels in .cache/wheels;
# both are reused, so running it again only runs the job.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

job=${1:-}
[ -n "$job" ] && shift
blender=${RTFX_BLENDER:-5.0}
if [ "${1:-}" = "--blender" ]; then
    blender=$2
    shift 2
fi

case "$blender" in
    4.5) bpy=4.5.15 py=3.11 ;;
    5.0) bpy=5.0.1 py=3.11 ;;
    5.3) bpy=5.3.0 py=3.13 ;;
    *) echo "rtfx.sh: --blender must be 4.5, 5.0 or 5.3, got '$blender'" >&2; exit 2 ;;
esac
tag=py${py/./}
requirements=requirements/$tag.txt

find_python() {
    local found
    if command -v "python$py" >/dev/null 2>&1 && "python$py" -c 'import venv' 2>/dev/null; then
        command -v "python$py"
        return
    fi
    if command -v pyenv >/dev/null 2>&1; then
        found=$(ls -d "$(pyenv root)"/versions/"$py".*/bin/"python$py" 2>/dev/null | sort -V | tail -n 1)
        if [ -n "$found" ]; then
            echo "$found"
            return
        fi
    fi
    echo "rtfx.sh: Python $py is needed for bpy $bpy; install it (for example with pyenv)" >&2
    exit 1
}

venv=.venv/blender-$blender
stamp="$venv/.rtfx-installed"
want="bpy==$bpy $(sha256sum "$requirements" | cut -c1-16)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    python=$(find_python)
    echo "rtfx.sh: setting up $venv (bpy $bpy, Python $py)" >&2
    rm -rf "$venv"
    "$python" -m venv "$venv"
    wheels=.cache/wheels/$tag
    mkdir -p "$wheels"
    if ! ls "$wheels"/bpy-"$bpy"-*.whl >/dev/null 2>&1; then
        "$venv/bin/python" -m pip download --quiet --no-deps --dest "$wheels" "bpy==$bpy"
    fi
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
        --find-links "$wheels" "bpy==$bpy" -r "$requirements"
    echo "$want" >"$stamp"
fi
python="$venv/bin/python"

case "$job" in
    demo)
        exec "$python" -m addon demo "$@"
        ;;
    test)
        "$python" -m ruff check .
        exec "$python" -m pytest "$@"
        ;;
    shell)
        [ "${1:-}" = "--" ] && shift
        PATH="$root/$venv/bin:$PATH" exec "$@"
        ;;
    *)
        echo "usage: bash tools/rtfx.sh demo|test|shell [--blender 4.5|5.0|5.3] [args]" >&2
        exit 2
        ;;
esac
