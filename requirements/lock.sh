#!/usr/bin/env bash
# `make lock`: move the Python lock forward, and keep the new one only if the project passes with it.
#
#   1. re-resolve pyproject.toml (base, test, bench and dask extras) and tools.in (pip, setuptools,
#      wheel) to the newest versions the index serves, with pip-compile from pip-tools (pinned below),
#      sha256 hashes for every file, into requirements/lock.txt.new;
#   2. print the version changes against requirements/lock.txt;
#   3. install the candidate into a fresh environment (.venv-lock) exactly as `make setup` does and
#      run `make test` there (which includes every benchmark's tiny mode);
#   4. only if that passes, replace requirements/lock.txt; otherwise keep it and say where the
#      candidate and its test log are.
#
# Options (environment): UPGRADE="numpy scipy" moves only those packages (pip-compile
# --upgrade-package); SKIP_TESTS=1 writes the candidate and its changes without testing or replacing.
set -euo pipefail
cd "$(dirname "$0")/.."
PIP_TOOLS=pip-tools==7.6.2
tools=.venv-lock-tools
cand=requirements/lock.txt.new

[ -x $tools/bin/pip-compile ] || { python3 -m venv $tools && $tools/bin/pip install -q "$PIP_TOOLS"; }
cp requirements/lock.txt "$cand"
if [ -n "${UPGRADE:-}" ]; then
  up=(); for p in $UPGRADE; do up+=(--upgrade-package "$p"); done
else
  up=(--upgrade)
fi
$tools/bin/pip-compile -q --generate-hashes --allow-unsafe --strip-extras --no-emit-find-links \
  --extra test --extra bench --extra dask "${up[@]}" -o "$cand" pyproject.toml requirements/tools.in

echo "version changes (old -> new):"
python3 requirements/lock_diff.py requirements/lock.txt "$cand"

if [ -n "${SKIP_TESTS:-}" ]; then echo "candidate written to $cand (not tested)"; exit 0; fi
rm -rf .venv-lock
log=requirements/lock-test.log
if make test VENV=.venv-lock LOCK="$cand" > "$log" 2>&1; then
  mv "$cand" requirements/lock.txt
  rm -rf .venv-lock
  echo "make test passed with the new versions: requirements/lock.txt replaced; run 'make setup' to install them"
else
  echo "make test failed with the new versions: requirements/lock.txt kept; candidate $cand, log $log" >&2
  tail -20 "$log" >&2
  exit 1
fi
