#!/usr/bin/env bash
# Checks every tracked C++ file against .clang-format (clang-format 14 from Debian); prints the
# files that differ. Usage: bash deploy/check_format.sh [--fix]
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cpp' '*.h')
if [ "${1:-}" = "--fix" ]; then
  clang-format -i --style=file "${files[@]}"
  exit 0
fi
bad=0
for f in "${files[@]}"; do
  if ! clang-format --style=file --dry-run -Werror "$f" >/dev/null 2>&1; then
    echo "format: $f differs from .clang-format (bash deploy/check_format.sh --fix)"
    bad=$((bad + 1))
  fi
done
echo "format: ${#files[@]} files checked, $bad differ"
[ "$bad" -eq 0 ]
