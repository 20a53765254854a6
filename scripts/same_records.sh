#!/usr/bin/env bash
# Records the fixed episode set (scripts/same_records.py) at git REF, in a temporary worktree,
# and in this checkout, and compares them: exit 0 when every record is identical.
#   bash scripts/same_records.sh REF      (e.g. HEAD, before committing a refactor)
set -euo pipefail
cd "$(dirname "$0")/.."
ref=${1:?usage: same_records.sh REF}
py=${PYTHON:-$PWD/.venv/bin/python}
export PYOPENGL_PLATFORM=${PYOPENGL_PLATFORM:-egl}
tmp=$(mktemp -d)
trap 'git worktree remove --force "$tmp/tree" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
git worktree add -q --detach "$tmp/tree" "$ref"
(cd "$tmp/tree" && "$py" "$OLDPWD/scripts/same_records.py" record "$tmp/before")
"$py" scripts/same_records.py record "$tmp/after"
"$py" scripts/same_records.py compare "$tmp/before" "$tmp/after"
[ -z "${KEEP:-}" ] || cp -r "$tmp/before" "$tmp/after" "$KEEP"
