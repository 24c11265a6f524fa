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
#
# Exit codes: lfwbatch nightly's own. 0 the run finished (whatever it found: faults are on
# the morning page, LFW_STATE/index.html), 2 bad input or an unwritable state folder,
# 75 another run still holds the state folder (nothing was done; the next night catches
# up), anything else: the run could not finish (see the log).
set -uo pipefail

env_file=${LFW_ENV:-/etc/lfwbatch/nightly.env}
# shellcheck disable=SC1090
[ -r "$env_file" ] && . "$env_file"

: "${LFW_ARCHIVE:?set LFW_ARCHIVE to the weld archive folder (or in $env_file)}"
state=${LFW_STATE:-/var/lib/lfwbatch/state}
log_dir=${LFW_LOG_DIR:-$state/logs}
keep_days=${LFW_KEEP_DAYS:-30}
command=${LFW_COMMAND:-lfwbatch}

if [ -n "${LFW_VENV:-}" ]; then
    # shellcheck disable=SC1091
    . "$LFW_VENV/bin/activate" || { echo "cannot activate $LFW_VENV" >&2; exit 2; }
fi
mkdir -p "$log_dir" || { echo "cannot create the log folder $log_dir" >&2; exit 2; }
log="$log_dir/nightly-$(date +%F).log"
find "$log_dir" -name 'nightly-*.log' -mtime "+$keep_days" -delete 2>/dev/null

args=(nightly "$LFW_ARCHIVE" --state "$state" --jobs "${LFW_JOBS:-2}" --json)
[ -n "${LFW_LIMITS:-}" ] && args+=(--limits "$LFW_LIMITS")
[ -n "${LFW_MACHINE:-}" ] && args+=(--machine "$LFW_MACHINE")
[ "${LFW_LEARN:-0}" = 1 ] && args+=(--learn)
if [ "${LFW_BACKEND:-loky}" = dask ]; then
    : "${LFW_SCHEDULER:?LFW_BACKEND=dask needs LFW_SCHEDULER, the address of the scheduler}"
    args+=(--backend dask --scheduler "$LFW_SCHEDULER")
fi

{
    echo "== $(date -Is) $command ${args[*]}"
    # shellcheck disable=SC2086  # LFW_COMMAND may be "python -m lfwbatch.cli"
    $command "${args[@]}"
    rc=$?
    echo "== $(date -Is) exit $rc"
} >>"$log" 2>&1
case "$rc" in
    0) ;;
    75) echo "lfwbatch nightly: another run still holds $state; nothing done (see $log)" >&2 ;;
    *) echo "lfwbatch nightly failed with exit $rc: see $log" >&2 ;;
esac
exit "$rc"
