#!/usr/bin/env bash
# The nightly lfwbatch run over the weld archive, as a site schedules it from cron.
#
# Settings come from the environment, or from the file named by LFW_ENV (default
# /etc/lfwbatch/nightly.env, read when it exists), as shell assignments:
#   LFW_ARCHIVE   the weld archive folder (required)
#   LFW_STATE     the state folder: ledger, results, morning page (default /var/lib/lfwbatch/state)
#   LFW_LIMITS    the limits database (optional: without it welds are validated, not diagnosed)
#   LFW_MACHINE   the machine sheet (optional: the packaged LF60 sheet)
#   LFW_LEARN     1 to add the new welds diagnosed healthy to the limits database
#   LFW_JOBS      worker processes (default 2)
#   LFW_BACKEND   loky (default) or dask; LFW_SCHEDULER the dask scheduler's address
#   LFW_VENV      a virtual environment to activate first (optional)
#   LFW_COMMAND   the lfwbatch command (default: lfwbatch)
#   LFW_LOG_DIR   where each night's log goes (default: LFW_STATE/logs); LFW_KEEP_DAYS logs kept (30)
#   LFW_CACHE_DIR the cache folder (default LFW_STATE/cache), exported as XDG_CACHE_HOME: the
#                 compiled model, in its lfwbatch/numba-HASH, is reused night after night
#                 whatever HOME cron gives (else each night compiles it again: a minute or more).
#                 Not NUMBA_CACHE_DIR: under XDG_CACHE_HOME lfwbatch keys the folder by a
#                 hash of its sources, so an upgrade never runs a stale compiled model (a
#                 NUMBA_CACHE_DIR already in the environment wins and is taken as it is).
#
# Exit codes: lfwbatch nightly's own, and 2 when the script cannot start it. 0 the run
# finished (whatever it found: faults are on the morning page, LFW_STATE/index.html),
# 2 bad input: a required setting unset (LFW_ARCHIVE; LFW_SCHEDULER with dask), a log or
# cache folder that cannot be created, or lfwbatch's bad input or unwritable state folder,
# 75 another run still holds the state folder (nothing was done; the next night catches
# up), anything else: the run could not finish. On failure one line on stderr, which cron
# mails, gives the exit code, the run's last error message and the log.
set -uo pipefail

env_file=${LFW_ENV:-/etc/lfwbatch/nightly.env}
# shellcheck disable=SC1090
[ -r "$env_file" ] && . "$env_file"

require() {  # require NAME WHAT: exit 2, naming the setting, when NAME is unset or empty
    [ -n "${!1:-}" ] && return
    echo "lfwbatch nightly: set $1 to $2, in the environment or in $env_file" >&2
    exit 2
}

last_error() {  # last_error LOG FROM: why the run logged from line FROM of LOG failed:
    # lfwbatch's last error message, else the run's last line (a shell or Python error)
    local out
    out=$(tail -n "+$2" "$1" | grep -v '^== ')
    { grep -E '^(error|nightly|internal error|interrupted): ' <<<"$out" || printf '%s\n' "$out"; } |
        tail -n 1 | sed -E 's/^(error|nightly): //'
}

require LFW_ARCHIVE "the weld archive folder"
if [ "${LFW_BACKEND:-loky}" = dask ]; then
    require LFW_SCHEDULER "the address of the dask scheduler (LFW_BACKEND=dask)"
fi
state=${LFW_STATE:-/var/lib/lfwbatch/state}
log_dir=${LFW_LOG_DIR:-$state/logs}
keep_days=${LFW_KEEP_DAYS:-30}
command=${LFW_COMMAND:-lfwbatch}
export XDG_CACHE_HOME=${LFW_CACHE_DIR:-$state/cache}

if [ -n "${LFW_VENV:-}" ]; then
    # shellcheck disable=SC1091
    . "$LFW_VENV/bin/activate" || { echo "cannot activate $LFW_VENV" >&2; exit 2; }
fi
mkdir -p "$log_dir" || { echo "cannot create the log folder $log_dir" >&2; exit 2; }
mkdir -p "$XDG_CACHE_HOME" ||
    { echo "cannot create the cache folder $XDG_CACHE_HOME: set LFW_CACHE_DIR" >&2; exit 2; }
log="$log_dir/nightly-$(date +%F).log"
: >>"$log" || { echo "cannot write the log $log: set LFW_LOG_DIR" >&2; exit 2; }
from=$(($(wc -l <"$log") + 1)) # this run's first line in the day's log
find "$log_dir" -name 'nightly-*.log' -mtime "+$keep_days" -delete 2>/dev/null

args=(nightly "$LFW_ARCHIVE" --state "$state" --jobs "${LFW_JOBS:-2}" --json)
[ -n "${LFW_LIMITS:-}" ] && args+=(--limits "$LFW_LIMITS")
[ -n "${LFW_MACHINE:-}" ] && args+=(--machine "$LFW_MACHINE")
[ "${LFW_LEARN:-0}" = 1 ] && args+=(--learn)
[ "${LFW_BACKEND:-loky}" = dask ] && args+=(--backend dask --scheduler "$LFW_SCHEDULER")

{
    echo "== $(date -Is) $command ${args[*]}"
    # shellcheck disable=SC2086  # LFW_COMMAND may be "python -m lfwbatch.cli"
    $command "${args[@]}"
    rc=$?
    echo "== $(date -Is) exit $rc"
} >>"$log" 2>&1
reason=$(last_error "$log" "$from")
case "$rc" in
    0) ;;
    75) echo "lfwbatch nightly: another run still holds $state; nothing done: $reason (see $log)" >&2 ;;
    *) echo "lfwbatch nightly failed with exit $rc: ${reason:-nothing in the log}; see $log" >&2 ;;
esac
exit "$rc"
