#!/usr/bin/env bash
# Set up and run the whole test suite on a fresh machine (the README's test command).
# Installs what the tests need: the package with its test extras, and Debian's chromium
# for the browser tests of the HTML reports. Then lint, format check and pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null 2>&1 || ! dpkg -s fonts-liberation >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1; then
        SUDO=""
        [ "$(id -u)" -ne 0 ] && SUDO="sudo"
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium fonts-liberation >/dev/null
    else
        echo "chromium is missing and apt-get is not available: install Debian's chromium" >&2
        exit 2
    fi
fi

python3 -m pip install -q --disable-pip-version-check -e '.[test]'
ruff check .
ruff format --check .
python3 -m pytest -q -n 2 "$@"
