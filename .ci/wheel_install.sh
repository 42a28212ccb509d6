#!/usr/bin/env bash
# The built wheel in a fresh venv, as a user installs it: pip resolves every dependency (torch 2.13.0, the
# CPU build, first, as the README says), then the entry points run from a directory outside the repository:
# `reqiba --help`, the shipped zoo configs, a one-line error naming the missing `zoo` extra, and an
# evaluation that loads the shipped IPNN weights. Run by .ci/run after the tests; a few minutes from pip's
# cache. Usage: bash .ci/wheel_install.sh  (PYTHON: the interpreter of the fresh venv, default python3;
# BUILD_PYTHON: the one that builds the wheel, default .venv/bin/python).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
start=$(date +%s)
"${BUILD_PYTHON:-$repo/.venv/bin/python}" -m pip wheel --quiet --no-deps --no-build-isolation -w "$work/dist" "$repo"
"${PYTHON:-python3}" -m venv "$work/venv"
py="$work/venv/bin/python"
"$py" -m pip install --quiet torch==2.13.0
"$py" -m pip install --quiet "$work"/dist/reqiba_sb3-*.whl
mkdir "$work/elsewhere"
cd "$work/elsewhere"
export MPLBACKEND=Agg
passed=0
check() {  # check NAME COMMAND...: the command must succeed
    local name=$1
    shift
    if "$@" > "$work/out.txt" 2>&1; then
        passed=$((passed + 1))
    else
        echo "wheel install: $name failed:"
        tail -20 "$work/out.txt"
        echo "0 passed, 1 failed"
        exit 1
    fi
}
check "the package comes from the venv" "$py" -c "import reqiba_sb3, sys; assert reqiba_sb3.__file__.startswith('$work/venv'), reqiba_sb3.__file__"
check "reqiba --help" "$work/venv/bin/reqiba" --help
check "the zoo configs ship in the wheel" "$py" -c "
import subprocess, sys
out = subprocess.run([sys.executable, '-m', 'reqiba_sb3.zoo', 'configs'], capture_output=True, text=True, check=True).stdout
names = {line.split()[0] for line in out.splitlines()}
assert {'dqn.yml', 'double_dqn.yml', 'double_dqn_fast.yml'} <= names, out"
check "without the zoo extra: one line naming it" "$py" -c "
import subprocess, sys
done = subprocess.run([sys.executable, '-m', 'reqiba_sb3.zoo', 'train'], capture_output=True, text=True)
assert done.returncode == 2 and done.stderr.count(chr(10)) == 1 and \"'zoo' extra\" in done.stderr, done.stderr"
check "reqiba evaluate with the shipped IPNN weights" "$work/venv/bin/reqiba" evaluate --schemes closest ipnn_only --episodes 1 --no-optimum --no-progress --out-dir "$work/eval"
grep -q "| ipnn_only " "$work/out.txt" || { echo "wheel install: no ipnn_only row"; echo "0 passed, 1 failed"; exit 1; }
echo "wheel install: the wheel and its dependencies in a fresh venv, in $(( $(date +%s) - start )) s"
echo "$passed passed, 0 failed"
